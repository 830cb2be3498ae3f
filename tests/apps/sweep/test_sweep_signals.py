"""Signals, orphans and closed pipes, in real processes.

Three sweeps run at once, each in its own process group with a pool of two workers: one gets
Ctrl-C (SIGINT to the whole group, as a terminal sends it), one SIGTERM, one SIGKILL (to the
parent alone: nothing can be caught).  Each must stop within seconds, SIGINT and SIGTERM with
one line and no traceback; no worker may outlive it; the resume (in this process) must run
exactly the trials not yet done, so the table ends with every planned trial once.  The trials
skip the physics (a 0.5 s sleep with an outcome that is a function of the trial's index): what
is tested is the processes and files, and it keeps the test short.
"""

import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

import lasertwin.apps.sweep.backends
from lasertwin.apps.sweep import load_sweep, plan_sweep, read_table, run_sweep
from lasertwin.apps.sweep.table import METRIC_COLUMNS

N = 24
SWEEP = f"""[sweep]
name = "sig"
[base]
"profile.ramp_s" = 0.5
"profile.hold_s" = 0.5
[grid]
"beam.power_w" = [{", ".join(str(0.5 + 0.01 * i) for i in range(N))}]
"""
# The child: lasertwin's command line with a physics-free trial (a sleep).
CHILD = """
import signal, sys, time
# Ctrl-C as a terminal's foreground job gets it, however the suite was started (a background job
# of a non-interactive shell inherits SIGINT ignored, and Python then keeps it ignored)
signal.signal(signal.SIGINT, signal.default_int_handler)
import lasertwin.apps.sweep.backends as backends
from lasertwin.apps.sweep.table import METRIC_COLUMNS

def execute(trial):
    time.sleep(0.5)  # 24 trials on 2 workers: 6 s in which the test's signal must land, even on a loaded machine
    out = {m: 0.1 * trial.index for m in METRIC_COLUMNS}
    out.update(status="ok", error="", interlock="", loop_time_s=0.5, wall_time_s=0.5, host="child")
    return out

backends.execute = execute
from lasertwin.apps.cli import main
sys.exit(main(sys.argv[1:]))
"""
SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM, "SIGKILL": signal.SIGKILL}


def fast_execute(trial):
    out = {m: 0.1 * trial.index for m in METRIC_COLUMNS}
    out.update(status="ok", error="", interlock="", loop_time_s=0.0, wall_time_s=0.0, host="parent")
    return out


def rows_in(path):
    try:
        return max(path.read_text().count("\n") - 1, 0)
    except OSError:
        return 0


def gone(proc):
    try:
        return not proc.is_running() or proc.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """Start the three sweeps and the closed-pipe run at once, then stop each sweep once it
    has written two rows.  Returns what each did."""
    root = tmp_path_factory.mktemp("signals")
    config = root / "sig.toml"
    config.write_text(SWEEP)
    procs = {}
    for name in SIGNALS:
        cmd = [sys.executable, "-c", CHILD, "sweep", str(config), "--out", str(root / name), "--backend", "process",
               "--workers", "2", "--no-progress", "--no-plot"]
        procs[name] = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                       start_new_session=True)
    read, write = os.pipe()
    os.close(read)  # `lasertwin ... | head -0`: nobody reads stdout
    pipe = subprocess.Popen([sys.executable, "-m", "lasertwin.apps.cli", "sweep", str(config), "--dry-run"], stdout=write,
                            stderr=subprocess.PIPE, text=True)
    os.close(write)
    deadline = time.monotonic() + 120
    sent: dict[str, dict] = {}
    while len(sent) < len(procs) and time.monotonic() < deadline:  # stop each once it has two rows
        for name, proc in procs.items():
            if name not in sent and (rows_in(root / name / "trials.csv") >= 2 or proc.poll() is not None):
                workers = psutil.Process(proc.pid).children(recursive=True) if proc.poll() is None else []
                if name == "SIGINT":
                    os.killpg(proc.pid, signal.SIGINT)  # the whole group, as Ctrl-C in a terminal
                else:
                    os.kill(proc.pid, SIGNALS[name])
                sent[name] = dict(t0=time.monotonic(), workers=workers)
        time.sleep(0.02)
    ended: dict[str, float] = {}
    while len(ended) < len(sent) and time.monotonic() < deadline:
        for name in sent:
            if name not in ended and procs[name].poll() is not None:
                ended[name] = time.monotonic() - sent[name]["t0"]
        time.sleep(0.02)
    time.sleep(0.5)  # the kernel's death signal to the workers, then their reaping
    results = {}
    for name, proc in procs.items():
        if proc.poll() is None:
            proc.kill()
        out, err = proc.communicate(timeout=30)
        workers = sent.get(name, {}).get("workers", [])
        results[name] = dict(code=proc.returncode, out=out, err=err, stop_s=ended.get(name, float("inf")),
                             workers=workers, left=[w.pid for w in workers if not gone(w)], out_dir=root / name)
        for w in workers:  # never leave one behind, even if the test fails
            if not gone(w):
                w.kill()
    _, pipe_err = pipe.communicate(timeout=60)
    results["pipe"] = dict(code=pipe.returncode, err=pipe_err)
    results["config"] = config
    return results


@pytest.mark.parametrize("name,code", [("SIGINT", 130), ("SIGTERM", 143), ("SIGKILL", -9)])
def test_a_signal_stops_the_sweep_at_once_and_leaves_no_worker(stopped, name, code):
    r = stopped[name]
    assert r["code"] == code, r["err"]
    assert len(r["workers"]) >= 2  # the pool was running
    assert r["left"] == [], f"workers outlived the sweep after {name}"
    print(f"{name}: stopped {r['stop_s']:.2f} s after the signal")
    assert r["stop_s"] < 5.0
    assert "Traceback" not in r["err"]
    if name != "SIGKILL":
        assert r["err"].strip().splitlines() == [
            f"lasertwin: interrupted ({name}): run the same command again to finish (done trials are kept)"]
        assert "ran " in r["out"]  # the summary of what was done was printed and written
        assert (r["out_dir"] / "summary.json").exists()


@pytest.mark.parametrize("name", list(SIGNALS))
def test_the_resume_runs_exactly_what_is_missing(stopped, name, monkeypatch, caplog):
    r = stopped[name]
    table = r["out_dir"] / "trials.csv"
    before = read_table(table)
    assert 2 <= len(before) < N
    monkeypatch.setattr(lasertwin.apps.sweep.backends, "execute", fast_execute)
    spec = load_sweep(stopped["config"])
    with caplog.at_level("WARNING", logger="lasertwin.apps.sweep"):
        out = run_sweep(spec, r["out_dir"], backend="serial", progress=False, plot=False)
    if name == "SIGKILL":  # the killed sweep could not clear its lock file: taken over
        assert "took over the stale lock" in caplog.text
    assert (out.ran, out.skipped) == (N - len(before), len(before))
    lines = table.read_text().splitlines()
    assert len(lines) == 1 + N  # header and one row per trial: nothing duplicated, nothing lost
    rows = read_table(table)
    assert [row["trial"] for row in rows] == [t.trial_id for t in plan_sweep(spec)]
    by_trial = {row["trial"]: row for row in rows}
    assert all(by_trial[row["trial"]] == row for row in before)  # the finished rows are kept as they were
    assert [row["rmse_measured_k"] for row in rows] == pytest.approx([0.1 * i for i in range(N)])


def test_a_closed_stdout_is_one_line(stopped):
    r = stopped["pipe"]
    assert r["code"] == 141
    assert r["err"].strip().splitlines() == ["lasertwin: error: stdout was closed (broken pipe); output lost"]
