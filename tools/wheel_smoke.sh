#!/usr/bin/env bash
# Wheel smoke test: build the project's wheel, install it (not editable) into a fresh
# venv, and run a short trial at each fidelity and `lasertwin run --nominal` from an empty temporary folder, so that
# nothing can come from the source tree (models/ must ship inside the wheel).
#
#   tools/wheel_smoke.sh            # uses python3 on PATH; PYTHON=... to choose another
#
# Exit status: 0 when the installed wheel runs; non-zero (with the failing step) otherwise.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
python="${PYTHON:-python3}"
work="$(mktemp -d "${TMPDIR:-/tmp}/lasertwin-wheel.XXXXXX")"
trap 'rm -rf "$work"' EXIT

echo "== wheel smoke: build"
"$python" -m pip wheel --quiet --no-deps --wheel-dir "$work/dist" "$repo"
wheel="$(ls "$work"/dist/lasertwin-*.whl)"
echo "built $(basename "$wheel")"
# the listing is read whole before matching: `grep -q` would stop reading at the first match, and
# under pipefail the lister's broken pipe would fail the check on a wheel that is fine
listing="$("$python" -m zipfile -l "$wheel")"
if ! grep -q 'lasertwin/models/panda_laser/fibre_holder.xml' <<<"$listing"; then
    echo "FAIL: the wheel does not contain models/panda_laser/fibre_holder.xml" >&2
    exit 1
fi
if ! grep -q 'lasertwin/apps/study/rigs/paper.toml' <<<"$listing"; then
    echo "FAIL: the wheel does not contain the paper's rig, lasertwin/apps/study/rigs/paper.toml" >&2
    exit 1
fi

echo "== wheel smoke: install into a fresh venv"
"$python" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet "$wheel"

echo "== wheel smoke: run from an empty folder"
mkdir "$work/elsewhere"
cd "$work/elsewhere"
"$work/venv/bin/python" - <<'PY'
import lasertwin
assert "site-packages" in lasertwin.__file__, f"lasertwin imported from {lasertwin.__file__}, not the installed wheel"
from lasertwin import BenchConfig, Profile, SpotTaskConfig, TrialConfig, run_trial
short = SpotTaskConfig(Profile(ramp_s=1.0, hold_s=1.0))
result = run_trial(TrialConfig(task=short))
assert result.status == "ok" and len(result.series["time_s"]) == 200, result.status
print(f"short trial from the wheel: RMSE {result.metrics['rmse_measured_k']:.2f} K, status {result.status}")
# the fast level's compiled loop from an installed package (numba compiles it into the install's cache)
fast = run_trial(TrialConfig(bench=BenchConfig(fidelity="fast"), task=short))
assert fast.status == "ok" and "compiled" in fast.timings_s, (fast.status, fast.timings_s)
print(f"short fast trial from the wheel (compiled loop): RMSE {fast.metrics['rmse_measured_k']:.2f} K")
# the default rig (the study's default) from the installed package
from dataclasses import replace
from lasertwin.apps.study import StudyConfig, load_rig
rig = load_rig()
default = replace(rig.study, rig=None, template=TrialConfig())
assert default == StudyConfig(), "the shipped paper rig's study is not the default study's"
assert rig.template.bench.evaporation.enabled and rig.path.endswith("paper.toml"), "the shipped rig is not the calibrated one"
print("the paper's rig from the wheel: the default study, calibrated")
PY
# the CLI end to end from the wheel; the fast level keeps CI short (the full twin ran above)
MPLBACKEND=Agg "$work/venv/bin/lasertwin" run --tissue gelatin --nominal --fidelity fast
echo "wheel smoke: OK"
