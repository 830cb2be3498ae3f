"""The README's examples run as they are shown.

Blocks of README.md, by their fence's language:

* ``python``: run as a script (``python block.py``) in a fresh temporary folder as the working
  directory, so whatever it writes lands there; when the next block is ``text``, that is what the
  script must print, exactly;
* ``console``: each ``$ lasertwin ...`` line is run, in a temporary folder that links the
  checkout's ``examples/`` and ``experiments/``, and must exit 0 (the lines after a command are
  its output as the README shows it; timings differ from run to run, so they are not compared);
* ``bash``: each ``lasertwin ...`` command is parsed by the real argument parser (flags, choices,
  values) and every ``examples/`` or ``experiments/`` file it names must exist; the test command
  must be the one ``.ci/run`` runs.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from lasertwin.apps.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```\n", re.S | re.M)
TEST_COMMAND = "python -m pytest -q -n auto"


def _blocks() -> list[tuple[str, str, int]]:
    text = README.read_text(encoding="utf-8")
    return [(m.group(1), m.group(2), text.count("\n", 0, m.start()) + 1) for m in FENCE.finditer(text)]


BLOCKS = _blocks()


def _python_cases() -> list:
    cases = []
    for i, (lang, body, line) in enumerate(BLOCKS):
        if lang == "python":
            expected = BLOCKS[i + 1][1] if i + 1 < len(BLOCKS) and BLOCKS[i + 1][0] == "text" else None
            cases.append(pytest.param(body, expected, id=f"python-line{line}"))
    return cases


def _console_cases() -> list:
    cases = []
    for lang, body, line in BLOCKS:
        if lang == "console":
            for k, cmd in enumerate(ln[2:] for ln in body.splitlines() if ln.startswith("$ ")):
                cases.append(pytest.param(cmd, id=f"console-line{line}-{k}"))
    return cases


def _bash_commands() -> list[tuple[list[str], int]]:
    out = []
    for lang, body, line in BLOCKS:
        if lang == "bash":
            for text in body.splitlines():
                for part in re.split(r"&&|;", text):
                    words = shlex.split(part, comments=True)
                    if words:
                        out.append((words, line))
    return out


def _env() -> dict[str, str]:
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": str(ROOT) + (os.pathsep + path if path else ""), "MPLBACKEND": "Agg"}


def test_the_readme_has_the_examples_it_promises():
    langs = [b[0] for b in BLOCKS]
    assert langs.count("python") >= 4 and langs.count("console") >= 2
    assert all(lang in ("python", "text", "console", "bash") for lang in langs), langs  # an unknown fence runs nothing
    for lang, body, line in BLOCKS:
        if lang == "python":
            imports = re.findall(r"^\s*(?:from|import)\s+(lasertwin[\w.]*)", body, flags=re.M)
            assert set(imports) <= {"lasertwin"}, f"line {line}: the README imports from lasertwin alone: {imports}"


@pytest.mark.parametrize("code, expected", _python_cases())
def test_python_block_runs_and_prints_what_the_readme_shows(code, expected, tmp_path):
    script = tmp_path / "example.py"
    script.write_text(code, encoding="utf-8")
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, env=_env(),
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    if expected is not None:
        assert out.stdout == expected


@pytest.mark.parametrize("command", _console_cases())
def test_console_command_runs(command, tmp_path):
    words = shlex.split(command)
    assert words[0] == "lasertwin", command
    for name in ("examples", "experiments"):
        (tmp_path / name).symlink_to(ROOT / name)
    out = subprocess.run([sys.executable, "-m", "lasertwin", *words[1:]], cwd=tmp_path, capture_output=True, text=True,
                         env=_env(), timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]


def test_bash_commands_parse_and_their_files_exist():
    commands = _bash_commands()
    seen = 0
    for words, line in commands:
        if words[0] == "lasertwin":
            seen += 1
            try:
                build_parser().parse_args(words[1:])
            except SystemExit as exit_:  # argparse's usage error
                pytest.fail(f"README line {line}: {shlex.join(words)} does not parse (exit {exit_.code})")
        for word in words:
            for path in re.findall(r"((?:examples|experiments)/[\w./-]+?)(?::\w+)?$", word):
                assert (ROOT / path).exists(), f"README line {line}: {path} does not exist"
    assert seen >= 1


def test_the_test_command_is_the_one_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert re.search(rf"^{re.escape(TEST_COMMAND)}$", ci, flags=re.M), ".ci/run no longer runs " + TEST_COMMAND
    assert re.search(r"pip install (--quiet )?-e '\.\[test,ray\]'", ci)
    readme = [" ".join(w) for w, _ in _bash_commands()]
    assert TEST_COMMAND in readme and "pip install -e .[test,ray]" in readme
    assert "pip install -e ." in readme and "lasertwin study" in readme
