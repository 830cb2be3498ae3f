"""The hard edges a hostile but realistic user finds, each run as that user runs it: the real
``lasertwin`` command in a process of its own (its own session, so that every process it starts
can be counted afterwards).

Each case asserts: the exit code (docs/cli.md), exactly one line on stderr that mentions
``lasertwin:`` and that it starts its own line with ``lasertwin: error`` (a progress bar's ``\\r``
before it counts as not starting it), what must be kept (the other trials' files, a folder's
bytes), and that no process of the command's session is left once it has exited.

Families: a plug-in controller that fails mid-trial (raises, returns NaN, a string, None, an
array, sleeps, kills its worker); resume (a trial's CSV cut, emptied or edited is run again, a
whole one is kept; sensitivity runs only its missing points); one writer per folder (study,
sweep, sensitivity, calibrate, region); inputs checked before any work (a FIFO, a device, a
sparse 100 MB log, a corrupt history, a target the rig cannot reach by heating); messages
(``--version``, the error line after a progress bar, pyabc quiet under ``--no-progress``).
Every case runs at the fast level with one specimen per tissue, trials ended early by the
failing controller or cut short by a config file.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FAILED, INPUT = 1, 3

#: The plug-in of the failure cases: from ``at_s`` on it misbehaves as ``mode`` says; with a
#: ``marker`` path only in the one trial that creates that file first (the others run clean).
BAD_CONTROLLER = '''
import math, os, time

import numpy as np


class Bad:
    def __init__(self, mode="raise", at_s=3.0, marker=""):
        self.mode, self.at_s, self.marker, self.armed = mode, at_s, marker, None

    def reset(self):
        pass

    def state(self):
        return {}

    def _mine(self):
        if self.armed is None:
            self.armed = True
            if self.marker:
                try:
                    os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
                except FileExistsError:
                    self.armed = False
        return self.armed

    def update(self, m, limits):
        if m.time_s >= self.at_s and self._mine():
            if self.mode == "raise":
                raise RuntimeError("boom")
            if self.mode == "sleep":
                time.sleep(1000)
            if self.mode == "die":
                os._exit(9)
            return {"nan": math.nan, "str": "hot", "none": None, "array": np.array([1e5, 2e5])}[self.mode]
        return 2.0 * limits.low_w_per_m2 + 1.0
'''


# ------------------------------------------------------------------------------------ helpers
def _session(sid: int) -> list[int]:
    """Pids of the processes still in session ``sid`` (Linux /proc)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                pids.append(int(entry.name))
    return pids


def cli(args: list[str], cwd: Path, timeout_s: float = 300.0) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``lasertwin ARGS`` in a new session; asserts that nothing
    of that session outlives it."""
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-m", "lasertwin", *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    deadline = time.monotonic() + 10.0
    while _session(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _session(proc.pid) == [], f"processes left behind by lasertwin {' '.join(args)}"
    return proc.returncode, out.decode(), err.decode()


def one_error_line(err: str) -> str:
    """The one line of ``err`` that mentions ``lasertwin:``; it must start its own line."""
    lines = [line for line in err.split("\n") if "lasertwin:" in line]
    assert len(lines) == 1, err
    assert lines[0].startswith(("lasertwin: error", "lasertwin: internal error")), repr(lines[0][-200:])
    return lines[0]


def tree(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` -> the SHA-256 of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name != ".lock"}


@pytest.fixture
def bad(tmp_path: Path) -> str:
    path = tmp_path / "bad.py"
    path.write_text(BAD_CONTROLLER)
    return f"{path}:Bad"


def study(bad_spec: str | None, out: Path, *extra: str, tissues=("gelatin",), params=()) -> list[str]:
    args = ["study", "--fidelity", "fast", "--trials", "1", "--record", "none", "--no-progress", "--out", str(out)]
    for t in tissues:
        args += ["--tissue", t]
    if bad_spec is not None:
        args += ["--controller", bad_spec]
    if params:
        args += ["--controller-params", *params]
    return args + list(extra)


def meta(out: Path, label: str) -> dict:
    return json.loads((out / "trials" / f"{label}.json").read_text())


# ---------------------------------------------------------------- a plug-in that fails mid-trial
THREE = ("gelatin", "liver", "bone")


def _failing_tick() -> int:
    """The tick at which the plug-in first sees a frame exposed at or after 3 s: the frame
    arrives the study rig's camera latency later, at the first 10 ms tick at or after it."""
    import math

    from lasertwin.apps.study import load_rig

    latency_s = load_rig().template.bench.camera.latency_s
    return math.ceil(round((3.0 + latency_s) / 0.01, 9))


def test_a_controller_that_raises_in_one_trial_of_three_fails_that_trial_only(tmp_path, bad):
    out = tmp_path / "s"
    code, _, err = cli(study(bad, out, "--workers", "2", tissues=THREE,
                             params=(f'marker="{tmp_path / "m"}"',)), tmp_path)
    assert code == FAILED
    line = one_error_line(err)
    statuses = {t: meta(out, f"{t}_0")["status"] for t in THREE}
    failed = [t for t, s in statuses.items() if s == "failed"]
    assert len(failed) == 1 and sorted(statuses.values()) == ["failed", "ok", "ok"]  # the healthy two kept
    assert f"1 of 3 trials failed: {failed[0]}_0" in line and "raised RuntimeError: boom" in line
    failure = meta(out, f"{failed[0]}_0")["failure"]
    tick = _failing_tick()
    assert failure["reason"] == "controller" and failure["time_s"] == pytest.approx(tick / 100) and failure["tick"] == tick
    rows = (out / "trials" / f"{failed[0]}_0.csv").read_text().splitlines()
    assert len(rows) == 1 + tick  # the rows before the failing tick


@pytest.mark.parametrize("mode,shown", [("nan", "returned nan (float)"), ("str", "returned 'hot' (str)"),
                                        ("none", "returned None (NoneType)"), ("array", "(ndarray)")])
def test_a_request_that_is_not_a_finite_number_fails_the_trial_at_its_tick(tmp_path, bad, mode, shown):
    out = tmp_path / "s"
    code, _, err = cli(study(bad, out, params=(f'mode="{mode}"',)), tmp_path)
    assert code == FAILED
    line = one_error_line(err)
    tick = _failing_tick()
    assert f"gelatin_0 (failed: the controller failed at tick {tick} (t = {tick / 100:.2f} s)" in line and shown in line
    assert meta(out, "gelatin_0")["status"] == "failed"


def test_a_controller_that_sleeps_is_ended_by_the_watchdog(tmp_path, bad):
    out = tmp_path / "s"
    t0 = time.monotonic()
    # the limit: well past a healthy 90 s trial's few seconds here, far short of the sleep's 1000 s
    code, _, err = cli(study(bad, out, "--trial-timeout", "25", "--workers", "2", tissues=("gelatin", "liver"),
                             params=('mode="sleep"', f'marker="{tmp_path / "m"}"')), tmp_path)
    assert code == FAILED and time.monotonic() - t0 < 200.0
    assert "(timeout: the trial ran past its wall-clock limit of 25 s)" in one_error_line(err)
    assert sorted(meta(out, f"{t}_0")["status"] for t in ("gelatin", "liver")) == ["ok", "timeout"]


def test_a_worker_that_dies_once_is_replaced_and_every_trial_runs(tmp_path, bad):
    # the first trial to pass 3 s kills its worker; run again (the marker taken), it runs clean
    out = tmp_path / "s"
    code, _, err = cli(study(bad, out, "--workers", "2", tissues=THREE,
                             params=('mode="die"', f'marker="{tmp_path / "m"}"')), tmp_path)
    assert code == 0, err
    assert [meta(out, f"{t}_0")["status"] for t in THREE] == ["ok", "ok", "ok"]


def test_trials_whose_worker_always_dies_are_reported_as_died(tmp_path, bad):
    out = tmp_path / "s"
    code, _, err = cli(study(bad, out, "--workers", "2", tissues=("gelatin", "liver"),
                             params=('mode="die"', "at_s=0.5")), tmp_path)
    assert code == FAILED
    line = one_error_line(err)
    assert "2 of 2 trials failed" in line and line.count("(died: the worker process running it died") == 2
    assert meta(out, "liver_0")["status"] == "died"


def test_a_sweep_goes_on_past_a_failing_trial_and_names_it(tmp_path, bad):
    (tmp_path / "s.toml").write_text(f'[sweep]\nname = "edge"\n[base]\n"fidelity" = "fast"\n"profile.ramp_s" = 1.0\n'
                                     f'"profile.hold_s" = 4.0\n"controller.spec" = "{bad}"\n'
                                     '[grid]\n"beam.power_w" = [0.6, 0.7]\n')
    code, out, err = cli(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "r"), "--backend", "process",
                          "--workers", "2", "--no-progress", "--no-plot"], tmp_path)
    assert code == FAILED
    line = one_error_line(err)
    assert "2 of 2 trials failed" in line and "failed: the controller failed at tick 302" in line
    assert "ran 2 trial(s)" in out


def test_a_sweep_whose_workers_die_records_each_trial_as_died_and_runs_them_all(tmp_path, bad):
    (tmp_path / "d.toml").write_text(f'[sweep]\nname = "d"\n[base]\n"fidelity" = "fast"\n"profile.ramp_s" = 0.5\n'
                                     f'"profile.hold_s" = 2.0\n"controller.spec" = "{bad}"\n'
                                     '"controller.params" = [["mode", "die"], ["at_s", 0.5]]\n'
                                     '[grid]\n"beam.power_w" = [0.6, 0.7, 0.8]\n')
    code, out, err = cli(["sweep", str(tmp_path / "d.toml"), "--out", str(tmp_path / "r"), "--backend", "process",
                          "--workers", "2", "--no-progress", "--no-plot"], tmp_path)
    assert code == FAILED and "ran 3 trial(s)" in out
    line = one_error_line(err)
    assert "3 of 3 trials failed" in line and line.count("(died: the worker process running it died") == 3
    rows = (tmp_path / "r" / "trials.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 and all(",error," in r and "died:" in r for r in rows[1:])  # each once


def test_run_ends_its_progress_bar_before_the_error_line(tmp_path, bad):
    code, _, err = cli(["run", "--fidelity", "fast", "--controller", bad], tmp_path)
    assert code == FAILED and "%|" in err  # a bar was drawn
    assert "the trial failed: the controller failed at tick 302" in one_error_line(err)


# -------------------------------------------------------------------- finished means checked
@pytest.fixture(scope="module")
def finished_study(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("finished")
    code, _, err = cli(study(None, base / "s", tissues=("gelatin", "liver")), base)
    assert code == 0, err
    return base / "s"


def _cut_to_a_quarter(csv: Path) -> None:
    lines = csv.read_text().splitlines(keepends=True)
    csv.write_text("".join(lines[: len(lines) // 4]))


@pytest.mark.parametrize("damage", [
    _cut_to_a_quarter,
    lambda csv: csv.write_text(""),
    lambda csv: csv.write_text(csv.read_text().replace("\n2", "\n3", 1)),  # one digit of one row
    lambda csv: csv.write_text(csv.read_text() + csv.read_text().splitlines(keepends=True)[-1]),  # a row too many
])
def test_a_damaged_trial_csv_is_run_again_and_a_whole_one_kept(tmp_path, finished_study, damage):
    import shutil

    out = tmp_path / "s"
    shutil.copytree(finished_study, out)
    whole = tree(out)
    damage(out / "trials" / "gelatin_0.csv")
    code, _, err = cli(study(None, out, tissues=("gelatin", "liver")), tmp_path)
    assert code == 0, err
    assert json.loads((out / "summary.json").read_text())["resumed_trials"] == 1  # liver_0 kept, gelatin_0 rerun
    again = tree(out)
    for name in ("trials/gelatin_0.csv", "trials/liver_0.csv", "trials/liver_0.json"):
        assert again[name] == whole[name]  # the rerun gives the same bytes; the whole trial untouched


def test_sensitivity_resumes_with_only_its_missing_points(tmp_path):
    (tmp_path / "g.toml").write_text('[sensitivity]\nname = "g"\ntissues = ["gelatin"]\nunknowns = ["gain_scale"]\n'
                                     'samples = 2\nbootstrap = 10\nspot_check = 0\n[base]\n"profile.ramp_s" = 0.5\n'
                                     '"profile.hold_s" = 0.5\n')
    args = ["sensitivity", str(tmp_path / "g.toml"), "--out", str(tmp_path / "r"), "--backend", "serial", "--no-progress"]
    code, _, err = cli(args, tmp_path)
    assert code == 0, err
    points = (tmp_path / "r" / "points.csv").read_text()
    assert points.count("\n") == 1 + 2 * 3  # N (D + 2) rows
    lines = points.splitlines(keepends=True)
    (tmp_path / "r" / "points.csv").write_text("".join(lines[:-2]))  # as if stopped two points short
    code, _, err = cli(args, tmp_path)
    assert code == 0, err
    again = (tmp_path / "r" / "points.csv").read_text()
    assert again.count("\n") == 1 + 2 * 3 and _rows(again) == _rows(points)  # the two missing, no duplicates
    assert again.splitlines()[:-2] == points.splitlines()[:-2]  # the rows kept, byte for byte
    code, _, err = cli(args, tmp_path)
    assert code == 0 and (tmp_path / "r" / "points.csv").read_text() == again  # nothing left to run


def _rows(text: str) -> list[list[str]]:
    """A table's rows without its wall-time column (the one value a rerun does not repeat)."""
    import csv
    import io

    rows = list(csv.reader(io.StringIO(text)))
    drop = rows[0].index("wall_time_s")
    return [r[:drop] + r[drop + 1:] for r in rows]


# ------------------------------------------------------------------------ one writer per folder
@pytest.fixture
def holder(tmp_path):
    """Hold ``folder``'s lock from another live process; yields its pid."""
    procs = []

    def hold(folder: Path) -> int:
        folder.mkdir(parents=True, exist_ok=True)
        code = ("import sys, time; from pathlib import Path; from lasertwin.apps.sweep.lock import folder_lock\n"
                "with folder_lock(Path(sys.argv[1]), 'test'):\n    print('held', flush=True); time.sleep(600)\n")
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        proc = subprocess.Popen([sys.executable, "-c", code, str(folder)], stdout=subprocess.PIPE, env=env)
        procs.append(proc)
        assert proc.stdout.readline().strip() == b"held"
        return proc.pid

    yield hold
    for proc in procs:
        proc.kill()
        proc.wait()


SWEEP = '[sweep]\nname = "w"\n[base]\n"fidelity" = "fast"\n"profile.ramp_s" = 0.5\n"profile.hold_s" = 0.5\n[grid]\n"beam.power_w" = [0.6]\n'
SENS = ('[sensitivity]\nname = "g"\ntissues = ["gelatin"]\nunknowns = ["gain_scale"]\nsamples = 2\nbootstrap = 10\n'
        'spot_check = 0\n')
CALIB = '[calibrate]\nname = "c"\nunknowns = ["gain_scale"]\npopulation = 4\ngenerations = 1\nfidelity = "fast"\n'


@pytest.mark.parametrize("command", [
    lambda t: study(None, t / "o"),
    lambda t: ["sweep", str(t / "c.toml"), "--out", str(t / "o"), "--backend", "serial"],
    lambda t: ["sensitivity", str(t / "c.toml"), "--out", str(t / "o"), "--backend", "serial"],
    lambda t: ["calibrate", str(t / "c.toml"), "--out", str(t / "o")],
    lambda t: ["region", "--tissue", "gelatin", "--hold", "0.1", "--ramp", "0.1", "--out", str(t / "o")],
], ids=["study", "sweep", "sensitivity", "calibrate", "region"])
def test_a_second_writer_is_refused_naming_the_holder(tmp_path, holder, command):
    args = command(tmp_path)
    config = {"sweep": SWEEP, "sensitivity": SENS, "calibrate": CALIB}.get(args[0])
    if config:
        (tmp_path / "c.toml").write_text(config)
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "keep.txt").write_text("the first writer's file\n")
    before = tree(tmp_path / "o")
    pid = holder(tmp_path / "o")
    code, _, err = cli(args, tmp_path)
    assert code == INPUT
    assert f"pid {pid}" in one_error_line(err)
    assert tree(tmp_path / "o") == before  # nothing touched


# ---------------------------------------------------------------- inputs checked before any work
@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "pipe.csv"
    os.mkfifo(path)
    return path


LOGS = '[calibrate]\nname = "c"\nunknowns = ["gain_scale"]\npopulation = 4\ngenerations = 1\nfidelity = "fast"\n' \
       '[target]\nkind = "logs"\ntissue = "gelatin"\nfiles = ["{log}"]\n'


def test_calibrate_refuses_a_fifo_log_before_writing(tmp_path, fifo):
    (tmp_path / "c.toml").write_text(LOGS.format(log=fifo))
    code, _, err = cli(["calibrate", str(tmp_path / "c.toml"), "--out", str(tmp_path / "o")], tmp_path, timeout_s=60)
    assert code == INPUT and "not a regular file" in one_error_line(err)
    assert not (tmp_path / "o").exists()


def test_calibrate_refuses_a_huge_log_unread(tmp_path):
    log = tmp_path / "huge.csv"
    with open(log, "wb") as fh:
        fh.truncate(100 << 20)  # sparse: 100 MB that costs no disk and would cost the RAM to read
    (tmp_path / "c.toml").write_text(LOGS.format(log=log))
    t0 = time.monotonic()
    code, _, err = cli(["calibrate", str(tmp_path / "c.toml"), "--out", str(tmp_path / "o")], tmp_path, timeout_s=60)
    assert code == INPUT and f"it has {100 << 20} bytes" in one_error_line(err)
    assert time.monotonic() - t0 < 30.0 and not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", ["calibrate", "sensitivity", "sweep"])
def test_a_config_that_is_not_a_regular_file_is_refused_unread(tmp_path, fifo, command):
    for config in (str(fifo), "/dev/zero"):
        code, _, err = cli([command, config, "--out", str(tmp_path / "o")], tmp_path, timeout_s=60)
        assert code == INPUT and "not a regular file" in one_error_line(err)
    assert not (tmp_path / "o").exists()


def test_calibrate_refuses_a_corrupt_history_and_touches_nothing(tmp_path):
    (tmp_path / "c.toml").write_text(CALIB)
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "abc.db").write_bytes(b"SQLite format 3\x00" + b"\xff" * 4000)
    before = tree(tmp_path / "o")
    code, _, err = cli(["calibrate", str(tmp_path / "c.toml"), "--out", str(tmp_path / "o"), "--no-progress"], tmp_path)
    assert code == INPUT and "not a readable pyabc history" in one_error_line(err)
    assert tree(tmp_path / "o") == before


@pytest.mark.parametrize("target", ["15", "21"])
def test_a_target_heating_cannot_meet_is_refused_with_the_range_that_can(tmp_path, target):
    # the region's nominal gelatin starts at 21 degC: a target at or below it is never reached
    code, _, err = cli(["region", "--tissue", "gelatin", "--target", target, "--out", str(tmp_path / "o")], tmp_path)
    line = one_error_line(err)
    assert code == INPUT and f"task.profile.target_c={target}.0" in line and "(21, 100] degC" in line
    if target == "21":
        return  # a sweep's drawn gelatin starts at 20.7 degC: 21 is a target it can reach
    # a sweep's drawn specimen starts near room temperature: the range names its own start
    (tmp_path / "w.toml").write_text(SWEEP.replace('[grid]', f'"profile.target_c" = {target}.0\n[grid]'))
    code, _, err = cli(["sweep", str(tmp_path / "w.toml"), "--out", str(tmp_path / "o")], tmp_path)
    line = one_error_line(err)
    assert code == INPUT and f"profile.target_c={target}.0" in line and "the rig only heats" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("case", ["run save a FIFO", "run save /dev/null", "bench report out /dev/null",
                                  "study trial-timeout 0", "study trial-timeout nan", "study trial-timeout a year"])
def test_an_output_that_is_not_a_regular_file_or_a_bad_watchdog_is_refused_before_work(tmp_path, fifo, case):
    args = {"run save a FIFO": ["run", "--fidelity", "fast", "--save", str(fifo)],
            "run save /dev/null": ["run", "--fidelity", "fast", "--save", "/dev/null"],
            "bench report out /dev/null": ["bench", "report", "--out", "/dev/null"],
            "study trial-timeout 0": study(None, tmp_path / "o", "--trial-timeout", "0"),
            "study trial-timeout nan": study(None, tmp_path / "o", "--trial-timeout", "nan"),
            "study trial-timeout a year": study(None, tmp_path / "o", "--trial-timeout", "31536000")}[case]
    t0 = time.monotonic()
    code, _, err = cli(args, tmp_path, timeout_s=60)
    line = one_error_line(err)
    assert code == INPUT and ("--save" in line or "out" in line or "--trial-timeout" in line)
    assert time.monotonic() - t0 < 30.0 and not (tmp_path / "o").exists()


@pytest.mark.parametrize("case,shown", [
    ("params /dev/zero", "neither key=value nor an existing TOML file"),
    ("params a FIFO", "neither key=value nor an existing TOML file"),
    ("params 2 MB", "of at most 1048576 bytes"),
    ("controller source 20 MB", "a controller's source has at most"),
])
def test_controller_files_that_are_not_small_regular_files_are_refused_before_any_trial(tmp_path, fifo, case, shown):
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(2 << 20)
    huge = tmp_path / "huge.py"
    with open(huge, "wb") as fh:
        fh.truncate(20 << 20)
    extra = {"params /dev/zero": ["--controller-params", "/dev/zero"],
             "params a FIFO": ["--controller-params", str(fifo)],
             "params 2 MB": ["--controller-params", str(big)],
             "controller source 20 MB": ["--controller", f"{huge}:Bad"]}[case]
    t0 = time.monotonic()
    code, _, err = cli(study(None, tmp_path / "o", *extra), tmp_path, timeout_s=60)
    assert code == INPUT and shown in one_error_line(err)
    assert time.monotonic() - t0 < 30.0 and not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------------- messages
def test_version_prints_the_version(tmp_path):
    from lasertwin import __version__

    code, out, err = cli(["--version"], tmp_path)
    assert code == 0 and out.strip() == f"lasertwin {__version__}" and err == ""


def test_calibrate_without_progress_prints_no_pyabc_lines(tmp_path):
    (tmp_path / "c.toml").write_text(CALIB + '[target]\ntissues = ["gelatin"]\ntrials = 2\n[predict]\ndraws = 0\n'
                                     '[base]\n"profile.ramp_s" = 0.5\n"profile.hold_s" = 0.5\n')
    args = ["calibrate", str(tmp_path / "c.toml"), "--out", str(tmp_path / "o"), "--no-progress"]
    code, _, err = cli(args, tmp_path)
    assert code == 0 and err == "", err
    first = tree(tmp_path / "o")
    code, _, err = cli(args, tmp_path)  # its own folder: resumed, not refused
    assert code == 0 and err == "", err
    assert tree(tmp_path / "o")["posterior.csv"] == first["posterior.csv"]


def test_region_ends_its_progress_bar_before_the_error_line(tmp_path, monkeypatch, capsys):
    # in this process: the region trial is replaced by one that draws half the bar and fails
    import lasertwin.apps.region.cli as region_cli
    from lasertwin.apps.cli import main

    def failing_trial(cfg, robot, progress=None):
        progress(0.5)
        raise RuntimeError("the solver broke")

    monkeypatch.setattr(region_cli, "run_region_trial", failing_trial)
    code = main(["region", "--tissue", "gelatin", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 5 and "50/" in err  # the bar was drawn halfway
    assert "internal error: RuntimeError: the solver broke" in one_error_line(err)


def test_a_sweep_on_ray_without_progress_prints_nothing_on_stderr(tmp_path):
    pytest.importorskip("ray")
    (tmp_path / "w.toml").write_text(SWEEP)
    code, _, err = cli(["sweep", str(tmp_path / "w.toml"), "--out", str(tmp_path / "o"), "--backend", "ray",
                        "--workers", "1", "--no-progress", "--no-plot"], tmp_path)
    assert code == 0 and err == "", err  # Ray's "Started a local Ray instance" INFO line included
