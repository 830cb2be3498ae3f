"""The command line's hard edges: every bad input through ``lasertwin.apps.cli.main`` (in-process).

The catalogue runs each case and asserts: the documented exit code (docs/cli.md), exactly one
line on stderr, no traceback, and nothing written (the sandbox folder is byte for byte as it
was).  Then the errors that happen while working: a full disk (ENOSPC injected into the table's
append) that loses and duplicates nothing on resume, an unexpected exception (one line and the
--debug hint; the traceback with --debug), an interrupt, a closed pipe, a failed trial.
"""

import errno
import json
from pathlib import Path

import pytest

import lasertwin.apps.perf
import lasertwin.apps.sweep.backends
from lasertwin.apps.cli import EXIT_CODES, main
from lasertwin.exceptions import CameraError, LaserTwinError, ViewerError
from lasertwin.apps.sweep import load_sweep, plan_sweep, read_table
from lasertwin.apps.sweep.table import METRIC_COLUMNS, Table, table_columns

SWEEP = """[sweep]
name = "edge"
[base]
"profile.ramp_s" = 0.5
"profile.hold_s" = 0.5
[grid]
"beam.power_w" = [0.6, 0.7, 0.8, 0.9]
"""
USAGE, INPUT, SYSTEM, INTERNAL, FAILED = 2, 3, 4, 5, 1


def fake_execute(trial):
    """A trial's outcome without the physics (these tests are about files and exit codes)."""
    out = {m: 0.1 * trial.index for m in METRIC_COLUMNS}
    out.update(status="ok", error="", interlock="", loop_time_s=0.0, wall_time_s=0.0, host="test")
    return out


def _manifest(t, fingerprint=None):
    fp = fingerprint or load_sweep(t / "ok.toml").fingerprint
    (t / "res").mkdir(exist_ok=True)
    (t / "res" / "sweep.json").write_text(json.dumps({"fingerprint": fp}))


def _table(t, edit):
    """A valid manifest and a one-row table whose row ``edit`` changes (column -> text)."""
    _manifest(t)
    spec = load_sweep(t / "ok.toml")
    columns = table_columns(spec)
    row = {c: "" for c in columns}
    row.update(trial="gelatin/g0/d0/k0", index="0", tissue="gelatin", status="ok")
    row.update(edit)
    (t / "res" / "trials.csv").write_text(",".join(columns) + "\n" + ",".join(row[c] for c in columns) + "\n")


def _write(name, data):
    def setup(t):
        (t / name).write_bytes(data)
    return setup


LONG = "n" * 300
# (case id, argv (with {t} for the sandbox), setup(t) or None, exit code)
CASES = [
    # usage errors (argparse): 2
    ("no command", [], None, USAGE),
    ("unknown command", ["bogus"], None, USAGE),
    ("sweep without config", ["sweep"], None, USAGE),
    ("unknown flag", ["sweep", "{t}/ok.toml", "--bogus"], None, USAGE),
    ("workers not an integer", ["sweep", "{t}/ok.toml", "--workers", "two"], None, USAGE),
    ("trials not an integer", ["study", "--trials", "1.5"], None, USAGE),
    ("unknown backend", ["sweep", "{t}/ok.toml", "--backend", "gpu"], None, USAGE),
    ("unknown tissue", ["study", "--tissue", "kidney"], None, USAGE),
    ("max-rmse not a number", ["study", "--max-rmse", "low"], None, USAGE),
    # flags: 3
    ("study workers 0", ["study", "--workers", "0"], None, INPUT),
    ("study workers negative", ["study", "--workers", "-2"], None, INPUT),
    ("study workers 10000", ["study", "--workers", "10000"], None, INPUT),
    ("study trials 0", ["study", "--trials", "0"], None, INPUT),
    ("study trials 1e9", ["study", "--trials", "1000000000"], None, INPUT),
    ("study seed negative", ["study", "--seed", "-1"], None, INPUT),
    ("max-rmse nan", ["study", "--max-rmse", "nan"], None, INPUT),
    ("max-rmse inf", ["study", "--max-rmse", "inf"], None, INPUT),
    ("max-rmse negative", ["study", "--max-rmse", "-1"], None, INPUT),
    ("sweep workers 0", ["sweep", "{t}/ok.toml", "--workers", "0"], None, INPUT),
    ("sweep workers negative", ["sweep", "{t}/ok.toml", "--workers", "-3"], None, INPUT),
    ("sweep workers 10000", ["sweep", "{t}/ok.toml", "--workers", "10000"], None, INPUT),
    ("sweep limit negative", ["sweep", "{t}/ok.toml", "--limit", "-1"], None, INPUT),
    ("address without ray", ["sweep", "{t}/ok.toml", "--out", "{t}/res", "--backend", "process", "--address", "auto"],
     None, INPUT),
    ("address malformed", ["sweep", "{t}/ok.toml", "--out", "{t}/res", "--address", "head:port"], None, INPUT),
    ("address where nothing listens", ["sweep", "{t}/ok.toml", "--out", "{t}/res", "--address", "ray://127.0.0.1:1"],
     None, INPUT),
    ("rerun of a trial not in the sweep", ["sweep", "{t}/ok.toml", "--out", "{t}/res", "--rerun", "gelatin/g9/d0/k0"],
     None, INPUT),
    ("rerun name malformed", ["sweep", "{t}/ok.toml", "--out", "{t}/res", "--rerun", "nonsense"], None, INPUT),
    ("region hold 1e12", ["region", "--hold", "1e12"], None, INPUT),
    ("region hold nan", ["region", "--hold", "nan"], None, INPUT),
    ("region ramp 0", ["region", "--ramp", "0"], None, INPUT),
    ("region power negative", ["region", "--power", "-1"], None, INPUT),
    ("region power nan", ["region", "--power", "nan"], None, INPUT),
    ("region radius 0", ["region", "--radius-mm", "0"], None, INPUT),
    ("run seed negative", ["run", "--seed", "-1"], None, INPUT),
    ("run snapshot rate 0", ["run", "--snapshot-rate", "0"], None, INPUT),
    # output paths: 3
    ("study out is a file", ["study", "--out", "{t}/a_file"], None, INPUT),
    ("study out under a file", ["study", "--out", "{t}/a_file/sub"], None, INPUT),
    ("study out name too long", ["study", "--out", "{t}/" + LONG], None, INPUT),
    ("study out path too long", ["study", "--out", "{t}/" + "d/" * 2100], None, INPUT),
    ("sweep out is a file", ["sweep", "{t}/ok.toml", "--out", "{t}/a_file"], None, INPUT),
    ("sweep out under a file", ["sweep", "{t}/ok.toml", "--out", "{t}/a_file/x/y"], None, INPUT),
    ("sweep out name too long", ["sweep", "{t}/ok.toml", "--out", "{t}/" + LONG], None, INPUT),
    ("region out is a file", ["region", "--out", "{t}/a_file"], None, INPUT),
    ("run save is a directory", ["run", "--save", "{t}/a_dir"], None, INPUT),
    ("run save under a file", ["run", "--save", "{t}/a_file/x.rrd"], None, INPUT),
    # config files: 3
    ("config missing", ["sweep", "{t}/missing.toml"], None, INPUT),
    ("config empty", ["sweep", "{t}/empty.toml"], _write("empty.toml", b""), INPUT),
    ("config only comments", ["sweep", "{t}/c.toml"], _write("c.toml", b"# nothing\n\n"), INPUT),
    ("config binary", ["sweep", "{t}/bin.toml"], _write("bin.toml", b"\x7fELF\x02\x01\x00\x00"), INPUT),
    ("config not UTF-8", ["sweep", "{t}/l1.toml"], _write("l1.toml", b'[sweep]\nname = "caf\xe9"\n'), INPUT),
    ("config a directory", ["sweep", "{t}/a_dir"], None, INPUT),
    ("config /dev/zero", ["sweep", "/dev/zero"], None, INPUT),
    ("config too large", ["sweep", "{t}/big.toml"], _write("big.toml", b"#" * (1 << 20) + b"\n"), INPUT),
    ("config not TOML", ["sweep", "{t}/bad.toml"], _write("bad.toml", b"[sweep\nname = 1\n"), INPUT),
    ("config unknown key", ["sweep", "{t}/k.toml"], _write("k.toml", b'[grid]\n"beam.powr_w" = [1.0]\n'), INPUT),
    # resume files: 3
    ("sweep.json truncated", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: ((t / "res").mkdir(), (t / "res" / "sweep.json").write_text('{"fingerprint": "ab')), INPUT),
    ("sweep.json a directory", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: (t / "res" / "sweep.json").mkdir(parents=True), INPUT),
    ("sweep.json of another sweep", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: _manifest(t, "0123456789abcdef"), INPUT),
    ("trials.csv a directory", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: (_manifest(t), (t / "res" / "trials.csv").mkdir()), INPUT),
    ("trials.csv without sweep.json", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: ((t / "res").mkdir(), (t / "res" / "trials.csv").write_text("trial\n")), INPUT),
    ("trials.csv index not a number", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: _table(t, {"index": "abc"}), INPUT),
    ("trials.csv index out of range", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: _table(t, {"index": "99"}), INPUT),
    ("trials.csv trial name not the plan's", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: _table(t, {"trial": "gelatin/g3/d0/k0"}), INPUT),
    ("trials.csv unknown status", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: _table(t, {"status": "done"}), INPUT),
    ("trials.csv other columns", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: (_manifest(t), (t / "res" / "trials.csv").write_text("a,b\n1,2\n")), INPUT),
    ("trials.csv not UTF-8", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: (_manifest(t), (t / "res" / "trials.csv").write_bytes(b"trial,\xff\xfe\n")), INPUT),
    ("lock is a directory", ["sweep", "{t}/ok.toml", "--out", "{t}/res"],
     lambda t: (_manifest(t), (t / "res" / ".lock").mkdir()), INPUT),
]


def snapshot(root):
    return {str(p.relative_to(root)): p.read_bytes() if p.is_file() else "dir" for p in sorted(root.rglob("*"))}


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # default output folders (results/...) land here
    (tmp_path / "ok.toml").write_text(SWEEP)
    (tmp_path / "a_file").write_text("not a folder\n")
    (tmp_path / "a_dir").mkdir()
    return tmp_path


def run_cli(argv, t, capsys):
    """(exit code, stdout, stderr) of ``lasertwin ARGV`` run in this process."""
    try:
        code = main([a.replace("{t}", str(t)) for a in argv])
    except SystemExit as stop:  # argparse's usage errors
        code = stop.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("case,argv,setup,expected", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_a_documented_code_and_writes_nothing(case, argv, setup, expected, sandbox, capsys):
    if setup is not None:
        setup(sandbox)
    before = snapshot(sandbox)
    code, _, err = run_cli(argv, sandbox, capsys)
    assert code == expected and code in EXIT_CODES, (case, code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lasertwin"), (case, err)
    assert "Traceback" not in err
    assert snapshot(sandbox) == before, f"{case}: something was written"


# ---------------------------------------------------------------------------- while working
def test_full_disk_is_one_line_and_the_resume_loses_and_duplicates_nothing(sandbox, capsys, monkeypatch):
    monkeypatch.setattr(lasertwin.apps.sweep.backends, "execute", fake_execute)
    append = Table.append
    calls = []

    def full_disk(self, row):
        calls.append(row["trial"])
        if len(calls) == 3:  # the third row: half of it reaches the disk, then ENOSPC
            with open(self.path, "ab") as fh:
                fh.write(b"gelatin/g2/d0/k0,2,gel")
            raise OSError(errno.ENOSPC, "No space left on device", str(self.path))
        append(self, row)

    monkeypatch.setattr(Table, "append", full_disk)
    argv = ["sweep", "{t}/ok.toml", "--out", "{t}/res", "--backend", "serial", "--no-progress", "--no-plot"]
    code, _, err = run_cli(argv, sandbox, capsys)
    assert code == SYSTEM and EXIT_CODES[code].startswith("system error")
    assert err.strip().splitlines() == [f"lasertwin: error: {sandbox / 'res' / 'trials.csv'}: No space left on device (ENOSPC)"]
    assert len(read_table(sandbox / "res" / "trials.csv")) == 2  # the two whole rows
    monkeypatch.setattr(Table, "append", append)  # space again
    code, out, err = run_cli(argv, sandbox, capsys)
    assert code == 0 and "ran 2 trial(s)" in out and "skipped 2 already done" in out
    text = (sandbox / "res" / "trials.csv").read_text()
    assert text.count("\n") == 1 + 4 and "gelatin/g2/d0/k0,2,gel\n" not in text  # the fragment was cut
    rows = read_table(sandbox / "res" / "trials.csv")
    assert [r["trial"] for r in rows] == [t.trial_id for t in plan_sweep(load_sweep(sandbox / "ok.toml"))]
    assert [r["rmse_measured_k"] for r in rows] == pytest.approx([0.0, 0.1, 0.2, 0.3])


@pytest.fixture
def failing_benchmark(monkeypatch):
    def use(error):
        def bench(quick=False):
            raise error
        monkeypatch.setattr(lasertwin.apps.perf, "get_benchmark", lambda name: bench)
    return use


@pytest.mark.parametrize("error,code,text", [
    (RuntimeError("something\nbroke"), INTERNAL,
     "lasertwin: internal error: RuntimeError: something broke (rerun with --debug for the traceback)"),
    (KeyboardInterrupt(), 130, "lasertwin: interrupted (SIGINT); finished results are kept"),
    (BrokenPipeError(errno.EPIPE, "Broken pipe"), 141, "lasertwin: error: stdout was closed (broken pipe); output lost"),
    (CameraError("spot out of view"), FAILED, "lasertwin: error: a trial failed: CameraError: spot out of view"),
    (OSError(errno.EACCES, "Permission denied", "/x"), SYSTEM, "lasertwin: error: /x: Permission denied (EACCES)"),
    (MemoryError(), SYSTEM, "lasertwin: error: out of memory"),
    (ViewerError("nothing listens at rerun+http://127.0.0.1:1/proxy"), SYSTEM,
     "lasertwin: error: nothing listens at rerun+http://127.0.0.1:1/proxy"),
    (LaserTwinError("cannot start or reach Ray"), INPUT, "lasertwin: error: cannot start or reach Ray"),
])
def test_errors_while_working_are_one_line(error, code, text, failing_benchmark, capsys, sandbox):
    failing_benchmark(error)
    assert main(["bench", "solver", "--quick"]) == code
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [text]


def test_debug_shows_the_traceback_with_the_same_code(failing_benchmark, capsys, sandbox):
    failing_benchmark(RuntimeError("boom"))
    assert main(["--debug", "bench", "solver"]) == INTERNAL
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and err.strip().splitlines()[-1].startswith("lasertwin: internal error")
    assert main(["bench", "solver", "--debug"]) == INTERNAL  # after the command too
    assert "Traceback" in capsys.readouterr().err


def huge_grid(bad=None):
    """4 keys x 56 values = 9.8 million trials, just under the 10 million cap."""
    lows = {"beam.power_w": 0.5, "camera.netd_k": 0.0, "camera.latency_s": 0.0, "camera.emissivity_setting": 0.9}
    lists = {k: [low + 1e-3 * i for i in range(56)] for k, low in lows.items()}
    if bad:
        lists[bad[0]][-1] = bad[1]
    grid = "\n".join(f'"{k}" = [{", ".join(map(str, v))}]' for k, v in lists.items())
    return f'[base]\n"profile.ramp_s" = 0.5\n"profile.hold_s" = 0.5\n[grid]\n{grid}\n'


def test_dry_run_of_a_grid_near_the_cap_costs_no_minutes(sandbox, capsys):
    # Counted from the spec, checked value by value, never materialised (9.8 million configs
    # would take hours to build and tens of gigabytes to hold).
    (sandbox / "huge.toml").write_text(huge_grid())
    code, out, err = run_cli(["sweep", "{t}/huge.toml", "--dry-run"], sandbox, capsys)
    assert code == 0, err
    n = 56 ** 4
    assert n < 10_000_000 and f"= {n} trials" in out
    assert f"{1 + 4 * 56} checks: every tissue, every grid value" in out
    # the last value of the last key is checked too, and refused naming the key and the value
    (sandbox / "bad.toml").write_text(huge_grid(bad=("camera.emissivity_setting", 1.5)))
    code, out, err = run_cli(["sweep", "{t}/bad.toml", "--dry-run"], sandbox, capsys)
    assert code == INPUT and err.strip().splitlines()[0].startswith("lasertwin: error: [grid] camera.emissivity_setting=1.5")
