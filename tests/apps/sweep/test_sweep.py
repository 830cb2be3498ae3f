"""Parameter sweeps: planning and seeding, validation before any trial, the crash-safe table and
resume, failing trials, and Ray against a serial run of the same points."""

import argparse
import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from lasertwin.exceptions import LaserTwinError, ParameterError
from lasertwin.apps.sweep import SweepSpec, add_sweep_arguments, find_trial, load_sweep, parse_sweep, plan_sweep, plan_trial, read_table, rerun_trial, run_sweep, run_sweep_from_args
from lasertwin.physics.tissue import TISSUE_RANGES

EXPERIMENTS = Path(__file__).resolve().parents[3] / "experiments"
#: Columns that differ between two runs of the same trial: timing and where it ran.
RUN_COLUMNS = {"wall_time_s", "loop_time_s", "host"}
SHORT = {"profile": {"ramp_s": 1.0, "hold_s": 1.0}}  # 2 s trials: ~0.3 s each on one core


def small(**sweep):
    """A 6-trial sweep: 2 powers x 3 netd draws, short trials."""
    head = {"name": "t", "seed": 7, "tissue": "gelatin"}
    head.update(sweep)
    return {
        "sweep": head,
        "base": SHORT,
        "grid": {"beam.power_w": [0.7, 1.0]},
        "random": {"draws": 3, "camera.netd_k": {"uniform": [0.0, 0.1]}},
    }


def comparable(rows):
    return [{k: v for k, v in r.items() if k not in RUN_COLUMNS} for r in rows]


def same(a, b):
    """Row lists equal value for value (NaN equal to NaN: metrics such as settling time can be NaN)."""
    assert len(a) == len(b)
    for ra, rb in zip(comparable(a), comparable(b)):
        assert ra.keys() == rb.keys()
        for k in ra:
            va, vb = ra[k], rb[k]
            if isinstance(va, float) and math.isnan(va):
                assert isinstance(vb, float) and math.isnan(vb), (ra["trial"], k)
            else:
                assert va == vb, (ra["trial"], k, va, vb)


# ------------------------------------------------------------------------------------- planning
def test_plan_size_order_and_values():
    spec = parse_sweep({
        "sweep": {"name": "p", "seed": 3, "tissues": ["gelatin", "bone"], "trials_per_point": 2},
        "grid": {"beam.power_w": [0.6, 0.9, 1.2], "controller": ["adaptive", "pi"]},
        "random": {
            "draws": 4,
            "beam.waist_m": {"loguniform": [1.2e-4, 2.4e-4]},
            "camera.netd_k": {"uniform": [0.0, 0.2]},
            "adaptive.gains": {"choice": [[1e-3, 1e-2, 1e-3], [4e-3, 4e-2, 4e-3]]},
            "camera.roi_size_px": {"uniform": [16, 32]},
        },
    })
    trials = plan_sweep(spec)
    assert len(trials) == spec.n_trials == 2 * 3 * 2 * 4 * 2
    assert [t.index for t in trials] == list(range(len(trials)))
    assert len({t.trial_id for t in trials}) == len(trials)
    for t in trials:
        v = dict(t.values)
        c = t.config
        # the grid is a cartesian product in file order (last key fastest)
        assert v["beam.power_w"] == [0.6, 0.9, 1.2][t.grid_index // 2] == c.bench.beam.power_w
        assert v["controller"] == ["adaptive", "pi"][t.grid_index % 2] == c.controller.spec
        assert 1.2e-4 <= c.bench.beam.waist_m <= 2.4e-4 and v["beam.waist_m"] == c.bench.beam.waist_m
        assert 0.0 <= c.bench.camera.netd_k <= 0.2
        assert c.controller.adaptive.gains in ((1e-3, 1e-2, 1e-3), (4e-3, 4e-2, 4e-3))
        assert isinstance(c.bench.camera.roi_size_px, int) and 16 <= c.bench.camera.roi_size_px <= 32
        assert c.bench.specimen.name == t.tissue
        lo, hi = TISSUE_RANGES[t.tissue]["conductivity_w_per_m_k"].low, TISSUE_RANGES[t.tissue]["conductivity_w_per_m_k"].high
        assert lo <= c.bench.specimen.conductivity_w_per_m_k <= hi
    # a draw's values are the same at every grid point and tissue; different draws differ
    by_draw = {}
    for t in trials:
        by_draw.setdefault(t.draw_index, set()).add(tuple((k, v) for k, v in t.values if k != "beam.power_w" and k != "controller"))
    assert all(len(s) == 1 for s in by_draw.values())
    assert len({next(iter(s)) for s in by_draw.values()}) == 4


def test_replicates_share_specimen_and_noise_across_points_and_trials_rerun_alone():
    spec = parse_sweep(small(trials_per_point=3))
    trials = plan_sweep(spec)
    for k in range(3):
        reps = [t for t in trials if t.replicate == k]
        assert len({t.config.bench.specimen for t in reps}) == 1  # common random numbers
        assert len({t.config.bench.seed for t in reps}) == 1
    assert len({t.config.bench.specimen for t in trials}) == 3
    assert len({t.config.bench.seed for t in trials}) == 3
    for t in trials:
        assert plan_trial(spec, t.tissue, t.grid_index, t.draw_index, t.replicate) == t
        assert find_trial(spec, t.trial_id) == t
    with pytest.raises(ParameterError, match="draw_index"):
        find_trial(spec, "gelatin/g0/d3/k0")
    with pytest.raises(ParameterError, match="trial"):
        find_trial(spec, "gelatin-g0")


def test_draws_of_a_key_do_not_depend_on_other_keys_or_tissues():
    a = plan_sweep(parse_sweep(small()))
    more = small(tissues=["liver", "gelatin"])
    del more["sweep"]["tissue"]
    more["random"]["camera.latency_s"] = {"uniform": [0.0, 0.05]}
    b = [t for t in plan_sweep(parse_sweep(more)) if t.tissue == "gelatin"]
    assert [t.config.bench.camera.netd_k for t in a] == [t.config.bench.camera.netd_k for t in b]
    assert [t.config.bench.specimen for t in a] == [t.config.bench.specimen for t in b]
    assert [t.config.bench.seed for t in a] == [t.config.bench.seed for t in b]
    c = plan_sweep(parse_sweep(small(seed=8)))
    assert [t.config.bench.camera.netd_k for t in a] != [t.config.bench.camera.netd_k for t in c]


def test_dotted_keys_as_nested_tables_and_optional_parents():
    quoted = tomllib.loads('[grid]\n"beam.power_w" = [0.5]\n"boundary.top.h_w_per_m2_k" = [150.0]\n'
                           '[base]\n"profile.ramp_s" = 2.0\n')
    nested = tomllib.loads("[grid]\nbeam.power_w = [0.5]\nboundary.top.h_w_per_m2_k = [150.0]\n"
                           "[base]\nprofile.ramp_s = 2.0\n")
    a, b = parse_sweep(quoted), parse_sweep(nested)
    assert a == b
    (t,) = plan_sweep(a)
    assert t.config.bench.beam.power_w == 0.5 and t.config.task.profile.ramp_s == 2.0
    # boundary defaults to None in TrialConfig: the sweep starts from Boundary()'s defaults
    assert t.config.bench.boundary.top.h_w_per_m2_k == 150.0 and t.config.bench.boundary.top.kind == "convective"


def test_old_and_new_keys_plan_the_same_trials_and_the_file_names_its_keys():
    old = {"sweep": {"name": "k", "seed": 2}, "base": {"profile.ramp_s": 2.0, "fidelity": "fast"},
           "grid": {"beam.power_w": [0.7, 1.0], "controller": ["adaptive", "pi"]},
           "random": {"draws": 2, "adaptive.gains": {"choice": [[1e-3, 1e-2, 1e-3], [2e-3, 2e-2, 2e-3]]}}}
    new = {"sweep": {"name": "k", "seed": 2}, "base": {"task.profile.ramp_s": 2.0, "bench.fidelity": "fast"},
           "grid": {"bench.beam.power_w": [0.7, 1.0], "controller.spec": ["adaptive", "pi"]},
           "random": {"draws": 2, "controller.adaptive.gains": {"choice": [[1e-3, 1e-2, 1e-3], [2e-3, 2e-2, 2e-3]]}}}
    a, b = parse_sweep(old), parse_sweep(new)
    # the keys as written: an old file's tables and fingerprint are those it always had
    assert a.swept_keys == ("beam.power_w", "controller", "adaptive.gains")
    assert b.swept_keys == ("bench.beam.power_w", "controller.spec", "controller.adaptive.gains")
    ta, tb = plan_sweep(a), plan_sweep(b)
    for x, y in zip(ta, tb):
        # the draws are seeded by the key as written, so compare the grid and base only
        assert x.config.bench == y.config.bench and x.config.task == y.config.task
        assert x.config.controller.spec == y.config.controller.spec
    assert {t.config.bench.fidelity for t in ta} == {"fast"} and {t.config.task.profile.ramp_s for t in ta} == {2.0}
    # nested tables of today's layout work as the old ones do
    nested = parse_sweep(tomllib.loads("[base]\nbench.beam.power_w = 0.5\ncontroller.spec = \"pi\"\n"))
    (t,) = plan_sweep(nested)
    assert t.config.bench.beam.power_w == 0.5 and t.config.controller.spec == "pi"


@pytest.mark.parametrize(
    "patch,name",
    [
        ({"base": {"beam.power_w": 1.0}, "grid": {"bench.beam.power_w": [1.0]}},
         r"\[grid\] bench.beam.power_w.*one section.*as beam.power_w"),
        ({"base": {"bench.seed": 4}}, r"\[base\] bench.seed"),
        ({"base": {"bench.specimen.name": "kidney"}}, r"\[base\] bench.specimen.name"),
        ({"grid": {"bench.beam.powr_w": [1.0]}}, r"\[grid\] bench.beam.powr_w.*did you mean bench.beam.power_w"),
        ({"grid": {"bench.grid": [1.0]}}, r"\[grid\] bench.grid.*not sweepable"),
    ],
)
def test_bad_keys_in_either_layout_name_the_key(patch, name):
    data = {"sweep": {"name": "x"}}
    data.update(patch)
    with pytest.raises(ParameterError, match=name):
        parse_sweep(data)


@pytest.mark.parametrize(
    "patch,name",
    [
        ({"grid": {"beam.powr_w": [1.0]}}, r"\[grid\] beam.powr_w.*did you mean beam.power_w"),
        ({"grid": {"beam.power_w": ["high"]}}, r"\[grid\] beam.power_w\[0\].*a number"),
        ({"grid": {"adaptive.gains": [[1e-3, 1e-2]]}}, r"\[grid\] adaptive.gains\[0\]"),
        ({"grid": {"camera.roi_size_px": [24.5]}}, r"\[grid\] camera.roi_size_px\[0\].*an integer"),
        ({"grid": {"beam.power_w": []}}, r"\[grid\] beam.power_w.*empty"),
        ({"grid": {"beam.power_w": 1.0}}, r"\[grid\] beam.power_w.*list"),
        ({"random": {"draws": 2, "camera.netd_k": {"uniform": [0.2, 0.1]}}}, r"\[random\] camera.netd_k.*lo > hi"),
        ({"random": {"draws": 2, "camera.netd_k": {"uniform": [0.1, 0.1]}}}, r"\[random\] camera.netd_k.*empty range"),
        ({"random": {"draws": 2, "beam.waist_m": {"loguniform": [0.0, 1e-4]}}}, r"\[random\] beam.waist_m.*0 < lo"),
        ({"random": {"draws": 2, "camera.netd_k": {"normal": [0.0, 0.1]}}}, r"\[random\] camera.netd_k.*unknown distribution"),
        ({"random": {"draws": 2, "controller": {"uniform": [0, 1]}}}, r"\[random\] controller.*choice"),
        ({"random": {"draws": 2, "controller": {"choice": []}}}, r"\[random\] controller.*empty choice"),
        ({"random": {"camera.netd_k": {"uniform": [0.0, 0.1]}}}, r"\[random\] draws"),
        ({"random": {"draws": 3}}, r"\[random\] draws"),
        ({"base": {"seed": 4}}, r"\[base\] seed"),
        ({"base": {"specimen.name": "kidney"}}, r"\[base\] specimen.name"),
        ({"base": {"beam": 1.0}}, r"\[base\] beam.*whole dataclass"),
        ({"base": {"beam.power_w": 1.0}, "grid": {"beam.power_w": [1.0]}}, r"\[grid\] beam.power_w.*one section"),
        ({"sweep": {"tissue": "kidney"}}, r"\[sweep\] tissues"),
        ({"sweep": {"trials_per_point": 0}}, r"\[sweep\] trials_per_point"),
        ({"sweep": {"trails_per_point": 2}}, r"\[sweep\] trails_per_point.*unknown key"),
        ({"gird": {"beam.power_w": [1.0]}}, r"\[gird\].*unknown section"),
    ],
)
def test_bad_sweep_is_rejected_when_read_naming_the_key(patch, name):
    data = {"sweep": {"name": "bad"}}
    for section, table in patch.items():
        data.setdefault(section, {}).update(table)
    with pytest.raises(ParameterError, match=name):
        parse_sweep(data)


@pytest.mark.parametrize(
    "grid,name",
    [
        ({"beam.power_w": [0.9, -1.0]}, r"\[grid\] beam.power_w.*power_w=-1"),
        ({"camera.drop_probability": [1.0]}, r"\[grid\] camera.drop_probability"),
        ({"controller": ["mpc"]}, r"\[grid\] controller.*'adaptive'"),
        ({"robot.target_xy_m": [[0.9, 0.0]]}, r"\[grid\] robot.target_xy_m"),
    ],
)
def test_values_the_dataclasses_reject_fail_before_any_trial(tmp_path, grid, name):
    spec = parse_sweep({"sweep": {"name": "bad"}, "base": SHORT, "grid": grid})  # types are right
    out = tmp_path / "out"
    with pytest.raises(ParameterError, match=name):
        run_sweep(spec, out, backend="serial", progress=False)
    assert not out.exists()  # nothing planned, nothing written, nothing run


def test_example_configs_are_valid(capsys):
    paths = sorted(EXPERIMENTS.glob("sweep_*.toml"))
    assert paths, "experiments/sweep_*.toml missing"
    parser = argparse.ArgumentParser()
    add_sweep_arguments(parser)
    for path in paths:
        assert run_sweep_from_args(parser.parse_args([str(path), "--dry-run"])) == 0
        spec = load_sweep(path)
        assert f"{spec.n_trials} trials" in capsys.readouterr().out


def test_core_import_does_not_need_ray():
    code = "import sys, lasertwin.apps.sweep.backends as s; assert 'ray' not in sys.modules; print(s.choose_backend('process', None))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "process"


def test_auto_backend_falls_back_to_the_process_pool(monkeypatch):
    import lasertwin.apps.sweep.backends as backends

    monkeypatch.setattr(backends, "ray_available", lambda: False)
    assert backends.choose_backend("auto", None) == "process"
    with pytest.raises(ParameterError, match="address"):
        backends.choose_backend("process", "ray://head:10001")


# -------------------------------------------------------------------------- table and resume
def test_interrupted_sweep_resumes_and_equals_an_uninterrupted_run(tmp_path):
    spec = parse_sweep(small())
    full = run_sweep(spec, tmp_path / "full", backend="serial", progress=False, plot=False)
    assert (full.ran, full.skipped, full.failed) == (6, 0, 0)
    reference = read_table(full.table_path)

    part = tmp_path / "part"
    first = run_sweep(spec, part, backend="serial", limit=2, progress=False, plot=False)
    assert (first.ran, first.skipped) == (2, 0)
    assert not first.summary["complete"] and first.summary["trials_done"] == 2
    # a crash in the middle of an append leaves a fragment of a row without its newline
    table = part / "trials.csv"
    with open(table, "a") as fh:
        fh.write("gelatin/g0/d2/k0,2,gelatin,0,2,0,12")
    assert len(read_table(table)) == 2  # the reader ignores it
    second = run_sweep(spec, part, backend="process", workers=2, limit=1, progress=False, plot=False)
    assert (second.ran, second.skipped) == (1, 2)
    third = run_sweep(spec, part, backend="serial", progress=False)
    assert (third.ran, third.skipped) == (3, 3)
    again = run_sweep(spec, part, backend="serial", progress=False, plot=False)
    assert (again.ran, again.skipped) == (0, 6)
    text = table.read_text()
    assert text.endswith("\n") and text.count("\n") == 7  # header + 6 whole rows, the fragment cut
    same(read_table(table), reference)
    summary = json.loads((part / "summary.json").read_text())
    assert summary["complete"] and summary["status"]["ok"] == 6
    rmse = np.array([r["rmse_measured_k"] for r in reference])
    assert summary["by_tissue"]["gelatin"]["rmse_measured_k"]["q50"] == pytest.approx(float(np.median(rmse)), rel=1e-12)
    assert (part / "rmse.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    try:
        import pyarrow.parquet as pq
    except ImportError:
        pq = None
    if pq is not None:  # the finished table, in plan order
        assert pq.read_table(part / "trials.parquet").column("trial").to_pylist() == [r["trial"] for r in reference]
    # another sweep cannot write into this folder
    with pytest.raises(LaserTwinError, match="another sweep"):
        run_sweep(parse_sweep(small(seed=8)), part, backend="serial", progress=False)


def test_failing_trial_is_recorded_and_the_sweep_goes_on(tmp_path):
    # A spot at the specimen's corner passes RobotConfig's checks, but the camera sees too few
    # specimen pixels around it for the Laplacian fit: the trial raises CameraError.
    spec = parse_sweep({
        "sweep": {"name": "fail", "seed": 1, "specimen": "nominal"},
        "base": SHORT,
        "grid": {"robot.target_xy_m": [[0.5, 0.0], [0.539, 0.039], [0.51, 0.0]]},
    })
    out = run_sweep(spec, tmp_path, backend="process", workers=2, progress=False)
    assert (out.ran, out.failed) == (3, 1)
    rows = read_table(out.table_path)
    assert [r["status"] for r in rows] == ["ok", "error", "ok"]
    assert rows[1]["error"].startswith("CameraError") and math.isnan(rows[1]["rmse_measured_k"])
    assert rows[1]["robot.target_xy_m"] == (0.539, 0.039)
    assert all(np.isfinite(r["rmse_measured_k"]) for r in (rows[0], rows[2]))
    assert out.summary["errors_total"] == 1 and out.summary["errors"][0]["trial"] == "gelatin/g1/d0/k0"
    assert out.summary["by_tissue"]["gelatin"]["error"] == 1
    # resuming skips the error; retry_errors runs it (alone) again
    assert run_sweep(spec, tmp_path, backend="serial", progress=False, plot=False).ran == 0
    retry = run_sweep(spec, tmp_path, backend="serial", retry_errors=True, progress=False, plot=False)
    assert (retry.ran, retry.failed) == (1, 1)
    assert len(read_table(out.table_path)) == 3


def test_rerun_alone_reproduces_the_row_and_cli_runs_a_sweep(tmp_path, capsys):
    data = small()
    data["grid"]["adaptive.gains"] = [[2e-3, 2e-2, 2e-3]]  # a tuple-valued column round-trips
    data["random"]["draws"] = 1
    config = tmp_path / "s.toml"
    config.write_text(_toml(data))
    parser = argparse.ArgumentParser()
    add_sweep_arguments(parser)
    out = tmp_path / "out"
    assert run_sweep_from_args(parser.parse_args([str(config), "--out", str(out), "--backend", "serial", "--no-progress"])) == 0
    text = capsys.readouterr().out
    assert "sweep t: 2/2 trials done" in text and "ran 2 trial(s) on serial" in text
    rows = read_table(out / "trials.csv")
    assert rows[1]["adaptive.gains"] == (2e-3, 2e-2, 2e-3)
    spec = load_sweep(config)
    result = rerun_trial(spec, rows[1]["trial"], out)
    for key in ("rmse_measured_k", "rmse_true_k", "overshoot_k", "max_true_c", "d_f_min_m", "d_f_max_m"):
        assert result.metrics[key] == rows[1][key]
    assert (out / "rerun" / "gelatin_g1_d0_k0.csv").exists()


def _toml(data):
    def value(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)

    lines = []
    for section, table in data.items():
        lines.append(f"[{section}]")
        lines += [f"{json.dumps(k)} = {value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------ Ray
@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'lasertwin[ray]'): Ray backend untested")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_ray_gives_the_same_trials_as_a_serial_run(tmp_path, local_ray):
    data = small(tissues=["gelatin", "bone"])
    del data["sweep"]["tissue"]
    data["random"]["draws"] = 1
    data["grid"]["robot.target_xy_m"] = [[0.5, 0.0], [0.539, 0.039]]  # half the points fail
    spec = parse_sweep(data)
    serial = run_sweep(spec, tmp_path / "serial", backend="serial", progress=False, plot=False)
    on_ray = run_sweep(spec, tmp_path / "ray", backend="ray", workers=2, progress=False, plot=False)
    assert on_ray.backend == "ray" and on_ray.ran == serial.ran == 8
    assert on_ray.failed == serial.failed == 4
    assert local_ray.is_initialized()  # run_sweep used the caller's Ray and left it running
    same(read_table(on_ray.table_path), read_table(serial.table_path))


def test_summary_ranks_runaways_first_and_quantiles_use_ok_trials(tmp_path):
    # An open-loop 2 MW/m^2 request boils gelatin within the first ticks: a runaway, whatever the
    # interlock does; the adaptive loop holds.
    spec = parse_sweep({
        "sweep": {"name": "rw", "specimen": "nominal"},
        "base": {**SHORT, "fixed_intensity_w_per_m2": 2.0e6, "safety.enabled": False},
        "grid": {"controller": ["adaptive", "fixed"]},
    })
    out = run_sweep(spec, tmp_path, backend="serial", progress=False)
    rows = read_table(out.table_path)
    assert [r["status"] for r in rows] == ["ok", "runaway"]
    assert rows[1]["max_true_c"] >= 100.0
    s = out.summary
    assert s["status"] == {"ok": 1, "interlock": 0, "runaway": 1, "error": 0}
    assert s["worst_points"][0]["point"] == "gelatin/g1/d0" and s["worst_points"][0]["runaways"] == 1
    q = s["by_tissue"]["gelatin"]["rmse_measured_k"]
    assert q["n"] == 1 and q["q05"] == q["q95"] == rows[0]["rmse_measured_k"]


def test_one_sweep_at_a_time_per_folder_and_a_stale_lock_is_taken_over(tmp_path, caplog):
    spec = parse_sweep(small())
    # A running sweep: another process holds the folder's record lock.
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
         "os.write(fd, f'{os.getpid()} host 0'.encode()); fcntl.lockf(fd, fcntl.LOCK_EX); print('held', flush=True); "
         "time.sleep(60)", str(tmp_path / ".lock")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(LaserTwinError, match=f"another sweep is running into .*pid {holder.pid}"):
            run_sweep(spec, tmp_path, backend="serial", progress=False)
        assert not (tmp_path / "trials.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    # Its owner is gone (killed: no clean-up ran), the file still names it: the next run takes
    # the lock over, says so, and runs.
    import socket

    (tmp_path / ".lock").write_text(f"{holder.pid} {socket.gethostname()} 0\n")
    with caplog.at_level("WARNING", logger="lasertwin.apps.sweep"):
        out = run_sweep(spec, tmp_path, backend="serial", limit=1, progress=False, plot=False)
    assert out.ran == 1 and f"stale lock of sweep pid {holder.pid}" in caplog.text
    assert (tmp_path / ".lock").read_text() == ""  # a clean end leaves no owner behind


def test_lazy_plan_names_and_skips_without_building_and_one_lock_per_process(tmp_path):
    from lasertwin.exceptions import OutputError
    from lasertwin.apps.sweep import iter_plan
    from lasertwin.apps.sweep.lock import folder_lock
    from lasertwin.apps.sweep.plan import trial_id_of

    spec = parse_sweep(small(trials_per_point=2))
    trials = plan_sweep(spec)
    assert [trial_id_of(spec, i) for i in range(spec.n_trials)] == [t.trial_id for t in trials]
    assert list(iter_plan(spec, skip={0, 5, 11})) == [t for t in trials if t.index not in {0, 5, 11}]
    # record locks do not exclude threads of one process: a set of held folders does
    with folder_lock(tmp_path):
        with pytest.raises(OutputError, match="in this process"):
            with folder_lock(tmp_path):
                pass
    with folder_lock(tmp_path):  # released on exit
        pass
