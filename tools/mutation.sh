#!/usr/bin/env bash
# Mutation testing of the loop and task modules with mutmut 3 ([tool.mutmut] in pyproject.toml), in
# a scratch copy of the repository (mutmut writes a mutants/ tree; nothing in the working tree
# changes).  docs/testing.md explains the choices and lists the equivalent survivors.
#
#   tools/mutation.sh [DEST] [TESTS...]
#     DEST   scratch folder (default /tmp/lasertwin-mutation; emptied first)
#     TESTS  test files to select instead of pyproject's list (e.g. to score an older suite)
#   MUTMUT_CHILDREN=2 (parallel mutants), MUTMUT_ONLY="lasertwin.physics.safety*" (a mutant-name glob)
#   MUTMUT_EVERY=K    a deterministic sample: every K-th mutant of each function
#                     (tools/mutation_sample.py) of MUTMUT_ONLY's module, else of only_mutate
#   MUTMUT_KEEP=1     reuse DEST (its stats and earlier results) instead of starting afresh
#   MUTMUT_NAMES="a b" run these mutants (e.g. survivors, to confirm a new test kills them)
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
dest="${1:-/tmp/lasertwin-mutation}"
shift || true
case "$dest" in /|"$repo"|"$repo"/*) echo "refusing DEST=$dest (must be a scratch folder outside the repo)" >&2; exit 2;; esac
[ -n "${MUTMUT_KEEP:-}" ] || rm -rf "$dest"
mkdir -p "$dest"
(cd "$repo" && tar cf - --exclude=.venv --exclude=.git --exclude=mutants --exclude=results --exclude=__pycache__ \
    --exclude='*.egg-info' lasertwin models tests tools pyproject.toml setup.py) | (cd "$dest" && tar xf -)
cd "$dest"
# The per-tick laws are marked @law (numba's register_jitable, lasertwin/common/jit.py) and mutmut
# leaves decorated functions alone: strip the marks in the scratch copy so that it mutates them.
# A mutmut trampoline cannot be compiled by numba, so every run goes to the Python loop there (the
# compiled loop only orders the same laws; tests/loop/test_fast_loop.py guards that, unmutated).
python - <<'PY'
import pathlib
import re

for path in pathlib.Path("lasertwin").rglob("*.py"):
    text = path.read_text(encoding="utf-8")
    stripped = re.sub(r"^@law\n", "", text, flags=re.M)
    if stripped != text:
        path.write_text(stripped, encoding="utf-8")
run = pathlib.Path("lasertwin/loop/compiled/run.py")
text = run.read_text(encoding="utf-8")
doc = '    """Why the run cannot go through :func:`run_compiled` from here ("" if it can)."""\n'
assert doc in text, "tools/mutation.sh: support()'s docstring moved; update the patch"
run.write_text(text.replace(doc, doc + '    return "mutation testing: the laws are mutmut trampolines"\n', 1), encoding="utf-8")
PY
if [ "$#" -gt 0 ]; then  # another test selection, e.g. the suite before a change
    python - "$@" <<'PY'
import re, sys
text = open("pyproject.toml", encoding="utf-8").read()
sel = "pytest_add_cli_args_test_selection = [" + ", ".join(f'"{t}"' for t in sys.argv[1:]) + "]"
text = re.sub(r"^pytest_add_cli_args_test_selection = \[.*\]$", sel, text, flags=re.M)
open("pyproject.toml", "w", encoding="utf-8").write(text)
PY
fi
targets=()
if [ -n "${MUTMUT_NAMES:-}" ]; then
    read -r -a targets <<< "$MUTMUT_NAMES"
elif [ -n "${MUTMUT_EVERY:-}" ]; then
    if [ -n "${MUTMUT_ONLY:-}" ]; then mod="${MUTMUT_ONLY%%\**}"; files=("${mod//.//}.py")
    else mapfile -t files < <(python -c 'import tomllib; print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["tool"]["mutmut"]["only_mutate"]))'); fi
    mapfile -t targets < <(python "$repo/tools/mutation_sample.py" "$MUTMUT_EVERY" "${files[@]}")
    printf '%s\n' "${targets[@]}" > sample.txt
    echo "sample: every ${MUTMUT_EVERY}-th mutant of ${files[*]}: ${#targets[@]} mutants (sample.txt)"
elif [ -n "${MUTMUT_ONLY:-}" ]; then
    targets=("$MUTMUT_ONLY")
fi
start=$(date +%s)
mutmut run --max-children "${MUTMUT_CHILDREN:-2}" "${targets[@]}" > mutmut-run.log 2>&1 || true
echo "mutmut ran $(( $(date +%s) - start )) s; log: $dest/mutmut-run.log"
mutmut results --all true > results.txt
if [ -n "${MUTMUT_EVERY:-}" ]; then  # score the sample alone (a kept DEST may hold other results)
    grep -F -f <(sed 's/$/:/' sample.txt) results.txt > results-sample.txt || true
    mv results.txt results-all.txt && cp results-sample.txt results.txt
fi
python "$repo/tools/mutation_score.py" --equivalent "$repo/tools/equivalent_mutants.txt" --json scores.json < results.txt
