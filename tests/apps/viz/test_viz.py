"""Tests of lasertwin.apps.viz: recordings are read back with Rerun's own reader (rerun.chunk.RrdReader)
and checked against the result they were made from; geometry against closed forms."""

from __future__ import annotations

import argparse
import dataclasses
import io
import math
import os
import shutil
import subprocess
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

import mujoco
import rerun as rr
from rerun.chunk import RrdReader

from lasertwin.physics import layout
from lasertwin.apps import viz
from lasertwin.apps.viz import colour, geometry
from lasertwin.physics import robot as robot_module
from lasertwin.physics.bioheat import Grid
from lasertwin.physics.camera import DETECTOR_SHAPE_PX, CameraConfig, ThermalCamera
from lasertwin.exceptions import ParameterError, ViewerError
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.spot import Profile
from lasertwin.apps.trial import Snapshot, SpotTaskConfig, TrialConfig, TrialResult
from lasertwin.bench.config import BenchConfig


# A 7-joint toy arm: l1 turns about z at (0, 0, 0.2); l2 sits 0.2 m along l1's x.  The tetrahedron
# mesh is off its centre of mass, so MuJoCo recentres it and moves the geom frame to compensate.
TOY_MJCF = """
<mujoco>
  <asset><mesh name="tet" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <geom name="specimen" type="box" size="0.04 0.04 0.01" pos="0.5 0 0.01"/>
    <body name="base" pos="0 0 0.1">
      <geom type="box" size="0.05 0.05 0.05" rgba="0.2 0.2 0.2 1"/>
      <body name="l1" pos="0 0 0.1">
        <joint name="j1" type="hinge" axis="0 0 1"/>
        <geom type="mesh" mesh="tet"/>
        <geom type="mesh" mesh="tet" group="3"/>
        <body name="l2" pos="0.2 0 0">
          <joint name="j2" type="hinge" axis="0 0 1"/>
          <geom type="capsule" size="0.02 0.05"/>
          <body name="l3" pos="0 0 0.05"><joint name="j3" axis="1 0 0"/><geom type="sphere" size="0.02"/>
          <body name="l4" pos="0 0 0.05"><joint name="j4" axis="1 0 0"/><geom type="cylinder" size="0.02 0.02"/>
          <body name="l5" pos="0 0 0.05"><joint name="j5" axis="1 0 0"/><geom type="ellipsoid" size="0.02 0.01 0.01"/>
          <body name="l6" pos="0 0 0.05"><joint name="j6" axis="1 0 0"/><geom type="sphere" size="0.01"/>
          <body name="l7" pos="0 0 0.05"><joint name="j7" axis="1 0 0"/><geom type="sphere" size="0.01"/>
          </body></body></body></body></body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

N_TICKS = 300  # 3 s at 10 ms
SNAP_EVERY = 50  # 0.5 s
GRID = Grid.uniform((0.08, 0.08, 0.02), (21, 19, 8))


@pytest.fixture(scope="module")
def toy_model():
    return mujoco.MjModel.from_xml_string(TOY_MJCF)


def _frame(image_c: np.ndarray, row0: int, col0: int = 0):
    from types import SimpleNamespace

    return SimpleNamespace(image_c=image_c, row0=row0, col0=col0)


def make_result(controller: str = "adaptive", snap_every: int = SNAP_EVERY, drop: tuple[int, ...] = (2,)) -> TrialResult:
    """A hand-built result with the twin's shapes: NaN where no frame arrived, one dropped frame."""
    rng = np.random.default_rng(7)
    t = np.arange(N_TICKS) * 0.01
    r = 21.0 + 29.0 * np.clip(t, 0, 1)
    got_frame = (np.arange(N_TICKS) % 7) != 3
    s = {
        "time_s": t, "reference_c": r,
        "reference_measured_c": np.where(got_frame, r - 0.1, np.nan),
        "t_measured_c": np.where(got_frame, r + 0.05 * rng.standard_normal(N_TICKS), np.nan),
        "t_true_c": r + 0.2, "laplacian_k_per_m2": np.where(got_frame, -2e6, np.nan),
        "i_request_w_per_m2": 1e4 + t, "i_delivered_w_per_m2": 1e4 + 0.9 * t,
        "d_f_command_m": 0.1 + 0.01 * t, "d_f_actual_m": 0.1 + 0.01 * t - 1e-4, "spot_radius_m": 1e-3 + 1e-4 * t,
        "frame_age_s": np.where(got_frame, 0.02, np.nan), "saturation": np.zeros(N_TICKS),
    }
    for key, v0 in (("a_T", 0.152), ("a_f", -0.288), ("a_r", 1.0)):
        s[key] = v0 + 0.01 * t if controller == "adaptive" else np.full(N_TICKS, np.nan)
    for j in range(7):
        s[f"q{j + 1}"] = 0.1 * j + 0.0 * t
    xc, yc, zc = GRID.x_centres_m, GRID.y_centres_m, GRID.z_centres_m
    win = CameraConfig().window
    h = int(win.split("x")[1])
    row0 = (DETECTOR_SHAPE_PX[0] - h) // 2
    snaps = []
    for i, k in enumerate(range(0, N_TICKS, snap_every)):
        amp = s["t_true_c"][k] - 21.0
        surface = 21.0 + amp * np.exp(-(xc[:, None] ** 2 + yc[None, :] ** 2) / 1e-4)
        section = 21.0 + amp * np.exp(-xc[:, None] ** 2 / 1e-4 - zc[None, :] / 2e-3)
        image = 21.0 + 0.1 * i + np.zeros((h, DETECTOR_SHAPE_PX[1]))
        q = np.array([s[f"q{j + 1}"][k] for j in range(7)])
        if i == 1:
            q[0] = math.pi / 2
        snaps.append(Snapshot(
            time_s=float(t[k]), surface_c=surface, section_c=section,
            frame=None if i in drop else _frame(image, row0), qpos=q,
            tip_position_m=np.array([0.5, 0.0, 0.02 + s["d_f_actual_m"][k]]), tip_rotation=np.diag([1.0, -1.0, -1.0]),
            spot_centre_m=np.array([1e-3 * i, -5e-4]), spot_radius_m=float(s["spot_radius_m"][k]),
        ))
    config = TrialConfig(bench=BenchConfig(grid=GRID),
                         task=SpotTaskConfig(Profile(target_c=50.0, ramp_s=1.0, hold_s=2.0)),
                         controller=controller)
    return TrialResult(config=config, series=s, metrics={"rmse_measured_k": 0.05}, wall_time_s=0.1, status="ok",
                       timings_s={}, snapshots=snaps)


def read(path: Path) -> dict[tuple[str, bool], list]:
    """(entity path, static) -> record batches of the recording's chunks."""
    out: dict[tuple[str, bool], list] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        out[(chunk.entity_path, chunk.is_static)].append(chunk.to_record_batch())
    return out


def times_s(batches: list) -> np.ndarray:
    return np.sort(np.concatenate([b.column("sim_time").to_numpy().astype("int64") for b in batches]) / 1e9)


def column(batches: list, name: str) -> list:
    rows = []
    for b in batches:
        if name in b.schema.names:
            t = (b.column("sim_time").cast("int64").to_pylist() if "sim_time" in b.schema.names
                 else [None] * b.num_rows)
            rows += [(tt, v) for tt, v in zip(t, b.column(name).to_pylist()) if v is not None]
    rows.sort(key=lambda tv: (tv[0] is not None, tv[0]))
    return [v for _, v in rows]


def first(batches: list, name: str) -> np.ndarray:
    """The first instance of a component in each row (rows in time order)."""
    return np.array([v[0] for v in column(batches, name)])


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, toy_model):
    result = make_result()
    path = tmp_path_factory.mktemp("rec") / "trial.rrd"
    out = viz.record_trial(result, path, robot_model=toy_model, recording_id="trial-under-test")
    return result, out, read(out)


# ---------------------------------------------------------------------------------------------- content


def test_recording_is_written_where_asked_with_no_leftovers(recorded):
    _, path, _ = recorded
    assert path.is_file() and path.stat().st_size > 0
    assert [p.name for p in path.parent.iterdir()] == ["trial.rrd"]
    reader = RrdReader(path)
    assert [(e.application_id, e.recording_id) for e in reader.recordings()] == [("lasertwin", "trial-under-test")]
    assert len(reader.blueprints()) == 1  # the default layout travels with the file


def test_series_sample_counts_and_time_range(recorded):
    result, _, data = recorded
    s = result.series
    expected = {
        "/series/temperature/reference": s["reference_c"],
        "/series/temperature/measured": s["t_measured_c"],
        "/series/temperature/true": s["t_true_c"],
        "/series/error/measured": s["t_measured_c"] - s["reference_measured_c"],
        "/series/error/true": s["t_true_c"] - s["reference_c"],
        "/series/focus/command": s["d_f_command_m"],
        "/series/focus/actual": s["d_f_actual_m"],
        "/series/spot_radius": s["spot_radius_m"],
        "/series/intensity/request": s["i_request_w_per_m2"],
        "/series/intensity/delivered": s["i_delivered_w_per_m2"],
        "/series/adaptive/a_T": s["a_T"],
        "/series/adaptive/a_f": s["a_f"],
        "/series/adaptive/a_r": s["a_r"],
    }
    for entity, values in expected.items():
        batches = data[(entity, False)]
        ok = np.isfinite(values)
        got_t = times_s(batches)
        np.testing.assert_allclose(got_t, s["time_s"][ok], atol=1e-9, err_msg=entity)
        got = np.array([v[0] for v in column(batches, "Scalars:scalars")])
        np.testing.assert_allclose(got, values[ok], rtol=1e-12, err_msg=entity)
    # The measured temperature only exists where a frame arrived.
    assert len(times_s(data[("/series/temperature/measured", False)])) == int(np.isfinite(s["t_measured_c"]).sum()) < N_TICKS
    every = np.concatenate([times_s(v) for (e, st), v in data.items() if not st])
    assert every.min() == pytest.approx(0.0) and every.max() == pytest.approx(s["time_s"][-1])


def test_snapshot_entities_one_row_per_snapshot(recorded):
    result, _, data = recorded
    snap_t = np.array([sn.time_s for sn in result.snapshots])
    with_frame = np.array([sn.time_s for sn in result.snapshots if sn.frame is not None])
    for entity in ("/world/specimen/surface", "/section/temperature", "/world/beam/cone", "/world/beam/footprint",
                   "/world/fibre_tip", "/world/robot/l1", "/world/robot/l7"):
        np.testing.assert_allclose(times_s(data[(entity, False)]), snap_t, atol=1e-9, err_msg=entity)
    for entity in ("/world/camera/image/spot", "/world/camera/image/stencil", "/world/camera/image/roi"):
        np.testing.assert_allclose(times_s(data[(entity, False)]), with_frame, atol=1e-9, err_msg=entity)
    assert len(column(data[("/world/camera/image", False)], "EncodedImage:blob")) == len(with_frame)
    # Static once: geometry, the specimen's pose and mesh, the camera's pose.
    for entity in ("/world", "/world/specimen", "/world/specimen/block", "/world/camera", "/notes/legend"):
        assert data[(entity, True)], entity
    assert data[("/world/specimen/surface", True)]


def test_images_decode_with_the_camera_window_and_section_shape(recorded):
    from PIL import Image

    result, _, data = recorded
    blobs = column(data[("/world/camera/image", False)], "EncodedImage:blob")
    frame = next(sn.frame for sn in result.snapshots if sn.frame is not None)
    img = Image.open(io.BytesIO(bytes(blobs[0][0])))
    assert img.format == "JPEG" and img.size == (frame.image_c.shape[1], frame.image_c.shape[0])
    res = column(data[("/world/camera/image", False)], "Pinhole:resolution")
    assert res[0][0] == [frame.image_c.shape[1], frame.image_c.shape[0]]
    sec = Image.open(io.BytesIO(bytes(column(data[("/section/temperature", False)], "EncodedImage:blob")[0][0])))
    half = max(3 * max(sn.spot_radius_m for sn in result.snapshots), 2e-3)  # three spot radii
    pixel = viz.SECTION_PIXEL_M  # a 1 mm spot: the finest pixels
    assert sec.size == (round(2 * half / pixel), round(min(half, 0.02) / pixel))
    half, depth, pixel, n_x, n_z, _, _ = geometry.section_geometry(0.033, GRID)  # w = 11 mm at d_f ~ 0.55 m
    assert depth == pytest.approx(0.02) and n_x == viz.SECTION_MAX_WIDTH_PX and n_z == round(0.02 / pixel)


def test_surface_vertex_colours_are_the_colour_map_of_the_surface(recorded):
    result, _, data = recorded
    colours = column(data[("/world/specimen/surface", False)], "Mesh3D:vertex_colors")
    t_range = viz.temperature_range_c(result)
    assert len(colours) == len(result.snapshots)
    for k in (0, len(colours) - 1):
        packed = np.array(colours[k], dtype=np.uint64)
        rgb = np.stack([(packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255], axis=-1)
        want = viz.colormap_rgb(result.snapshots[k].surface_c.reshape(-1), t_range)
        np.testing.assert_array_equal(rgb, want)
    # The vertices are the solver's surface cell centres (row-major over x, then y).
    verts = np.array(column(data[("/world/specimen/surface", True)], "Mesh3D:vertex_positions")[0])
    xx, yy = np.meshgrid(GRID.x_centres_m, GRID.y_centres_m, indexing="ij")
    np.testing.assert_allclose(verts[:, :2], np.column_stack([xx.ravel(), yy.ravel()]), atol=1e-7)


def test_colour_range_spans_initial_temperature_to_hottest_and_is_in_the_legend(recorded):
    result, _, data = recorded
    lo, hi = viz.temperature_range_c(result)
    assert lo == math.floor(result.config.bench.specimen.initial_temperature_c)
    assert hi == math.ceil(max(np.nanmax(result.series["t_true_c"]), 50.0))
    text = column(data[("/notes/legend", True)], "TextDocument:text")[-1]  # static: the last write wins
    text = text[0] if isinstance(text, list) else text
    assert f"[{lo:g}, {hi:g}] degC" in text and "rmse_measured_k: 0.05" in text and "Camera image" in text


def test_colormap_ends_clipping_and_nan():
    lut = colour.lut()
    out = viz.colormap_rgb(np.array([20.0, 60.0, -5.0, 99.0, np.nan, 40.0]), (20.0, 60.0))
    np.testing.assert_array_equal(out[[0, 2, 4]], np.repeat(lut[:1], 3, axis=0))
    np.testing.assert_array_equal(out[[1, 3]], np.repeat(lut[-1:], 2, axis=0))
    np.testing.assert_array_equal(out[5], lut[128])  # mid-range: (40-20)/40*255 = 127.5 -> 128
    # "inferno" gets brighter monotonically: a hotter surface must never look darker.
    luminance = lut.astype(float) @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(luminance) > -1.0)
    with pytest.raises(ParameterError):
        viz.colormap_rgb([1.0], (5.0, 5.0))


# ---------------------------------------------------------------------------------------------- geometry


def test_body_transforms_are_forward_kinematics(recorded):
    result, _, data = recorded
    tr = first(data[("/world/robot/l2", False)], "Transform3D:translation")
    # Snapshot 1 has q1 = pi/2: l2 = base (0, 0, 0.1) + l1 (0, 0, 0.1) + Rz(pi/2) (0.2, 0, 0).
    np.testing.assert_allclose(tr[1], [0.0, 0.2, 0.2], atol=1e-6)
    q = result.snapshots[0].qpos  # q1 = 0, q2 = 0.1: l2 at (0.2, 0, 0.2), yaw 0 + 0.1
    np.testing.assert_allclose(tr[0], [0.2, 0.0, 0.2], atol=1e-6)
    quat = first(data[("/world/robot/l2", False)], "Transform3D:quaternion")[0]  # xyzw
    yaw = q[0] + q[1]
    np.testing.assert_allclose(np.abs(quat), np.abs([0, 0, math.sin(yaw / 2), math.cos(yaw / 2)]), atol=1e-6)
    # Bodies welded to the world get one static pose, the base at (0, 0, 0.1).
    base = first(data[("/world/robot/base", True)], "Transform3D:translation")
    np.testing.assert_allclose(base[0], [0.0, 0.0, 0.1], atol=1e-7)
    assert not data[("/world/robot/base", False)]


def test_mesh_vertices_land_where_the_mjcf_put_them(recorded, toy_model):
    """MuJoCo recentres meshes on their centre of mass; geom pose x mesh vertices must give back
    the MJCF's tetrahedron in l1's frame."""
    _, _, data = recorded
    geoms = [e for (e, st) in data if st and e.startswith("/world/robot/l1/geom_")]
    assert len(geoms) == 1  # the collision copy (group 3) is not drawn twice
    batches = data[(geoms[0], True)]
    verts = np.array(column(batches, "Mesh3D:vertex_positions")[0])
    t = first(batches, "Transform3D:translation")[0]
    x, y, z, w = first(batches, "Transform3D:quaternion")[0]
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.array([w, x, y, z]))
    local = verts @ rot.reshape(3, 3).T + t
    want = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]])
    assert sorted(map(tuple, np.round(local, 6))) == sorted(map(tuple, want))
    # Primitive shapes come through as Rerun primitives; planes and the specimen geom do not.
    kinds = {name.split(":")[0] for (e, st), batches in data.items() if st and e.startswith("/world/robot/")
             for b in batches for name in b.schema.names}
    assert {"Boxes3D", "Capsules3D", "Ellipsoids3D", "Cylinders3D", "Mesh3D"} <= kinds
    assert not any(e.startswith("/world/robot/fixtures/") for (e, st) in data)


def test_beam_footprint_is_the_spot_radius_on_the_plane():
    plane = layout.default_tissue_plane()
    spot = plane.to_world(np.array([0.001, -0.002, 0.0]))
    w = 2.5e-3
    for tilt in (0.0, 0.3):
        c, s = math.cos(tilt), math.sin(tilt)
        rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ np.diag([1.0, -1.0, -1.0])
        axis = rot[:, 2]
        tip = spot - 0.2 * axis
        ellipse, lines = geometry.beam_geometry(tip, rot, spot, w, plane)
        np.testing.assert_allclose(ellipse[:, 2], plane.origin_m[2], atol=1e-12)  # on the tissue
        rel = ellipse - spot
        perp = rel - (rel @ axis)[:, None] * axis  # distance from the beam axis
        np.testing.assert_allclose(np.linalg.norm(perp, axis=1), w, rtol=1e-12)
        # Semi-axes of the footprint: w across the tilt and w / cos(tilt) along it.
        assert np.linalg.norm(rel, axis=1).max() == pytest.approx(w / c, rel=1e-3)
        assert all(np.allclose(line[0], tip) for line in lines)


def test_spot_marker_is_where_the_camera_model_images_the_spot(tmp_path):
    result = make_result(snap_every=100, drop=())
    path = viz.record_trial(result, tmp_path / "t.rrd", include_robot=False)
    data = read(path)
    pos, rot = layout.camera_pose()
    cam = ThermalCamera(CameraConfig(), pos, rot, layout.default_tissue_plane(), GRID.x_centres_m, GRID.y_centres_m,
                        np.random.default_rng(0))
    points = column(data[("/world/camera/image/spot", False)], "Points2D:positions")
    assert len(points) == len(result.snapshots)
    for sn, pts in zip(result.snapshots, points):
        u, v = cam.project(sn.spot_centre_m)
        # Rerun's pixel (i, j) spans [i, i + 1): the camera's integer pixel centre is at +0.5.
        np.testing.assert_allclose(pts[0], [u - sn.frame.col0 + 0.5, v - sn.frame.row0 + 0.5], atol=1e-3)
    # The controller's region is the camera's own: same origin as ThermalCamera.roi_origin.
    boxes = column(data[("/world/camera/image/roi", False)], "Boxes2D:centers")
    half = column(data[("/world/camera/image/roi", False)], "Boxes2D:half_sizes")
    for sn, centre, hs in zip(result.snapshots, boxes, half):
        row0, col0 = cam.roi_origin(sn.spot_centre_m)
        np.testing.assert_allclose(np.array(centre[0]) - np.array(hs[0]), [col0 - sn.frame.col0, row0 - sn.frame.row0])


def test_interpolation_is_exact_on_linear_fields():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 1, 12))
    z = np.sort(rng.uniform(0, 2, 7))
    xt, zt = np.linspace(x[0], x[-1], 40), np.linspace(z[0], z[-1], 30)
    field = 3 * x[:, None] - 2 * z[None, :] + 1  # bilinear interpolation reproduces it exactly
    kx, fx = geometry.interp_weights(x, xt)
    kz, fz = geometry.interp_weights(z, zt)
    out = geometry.interp(geometry.interp(field, kz, fz, axis=1), kx, fx, axis=0)
    np.testing.assert_allclose(out, 3 * xt[:, None] - 2 * zt[None, :] + 1, atol=1e-12)
    # Beyond the ends it holds the end value (no extrapolation of the top cell).
    k, f = geometry.interp_weights(x, np.array([x[0] - 1, x[-1] + 1]))
    np.testing.assert_allclose(geometry.interp(x, k, f, axis=0), [x[0], x[-1]])


# ---------------------------------------------------------------------------------------------- outputs


def test_no_output_asked_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = make_result()
    assert viz.record_trial(result) is None
    parser = argparse.ArgumentParser()
    viz.add_viewer_args(parser)
    options = viz.viewer_options(parser.parse_args([]))
    assert not options.enabled
    assert viz.record_from_options(result, options) is None
    recorder = viz.open_recorder(result.config, options)
    assert not recorder.enabled and not recorder.snapshot(result.snapshots[0]) and recorder.close(result) is None
    assert list(tmp_path.iterdir()) == []


def test_viewer_arguments():
    parser = argparse.ArgumentParser()
    viz.add_viewer_args(parser)
    o = viz.viewer_options(parser.parse_args(["--save", "out/run.rrd", "--connect"]))
    assert o.enabled and o.save == Path("out/run.rrd") and o.connect == viz.DEFAULT_GRPC_URL and not o.spawn
    assert o.snapshot_period_s == pytest.approx(viz.DEFAULT_SNAPSHOT_PERIOD_S)
    o = viz.viewer_options(parser.parse_args(["--spawn", "--snapshot-rate", "5", "--connect", "rerun+http://h:1/proxy"]))
    assert o.spawn and o.connect == "rerun+http://h:1/proxy" and o.snapshot_period_s == pytest.approx(0.2)
    with pytest.raises(ParameterError, match="snapshot_rate"):
        viz.viewer_options(parser.parse_args(["--snapshot-rate", "0"]))
    with pytest.raises(ParameterError, match="path"):
        viz.viewer_options(parser.parse_args(["--save", "run.csv"]))


def test_snapshot_rate_thins_the_snapshots(tmp_path):
    result = make_result(snap_every=5, drop=())  # 20 Hz
    path = viz.record_trial(result, tmp_path / "t.rrd", include_robot=False, snapshot_rate_hz=4.0)
    t = times_s(read(path)[("/world/specimen/surface", False)])
    np.testing.assert_allclose(t, np.arange(0.0, 3.0, 0.25), atol=1e-9)


def test_recording_id_follows_the_trial(tmp_path):
    """The same trial gives the same recording (and the same content); another trial another id,
    so that two trials never merge in one viewer; a pi run has no adaptive plots."""
    result = make_result(controller="pi")
    a = viz.record_trial(result, tmp_path / "a.rrd", include_robot=False)
    b = viz.record_trial(result, tmp_path / "b.rrd", include_robot=False)
    c = viz.record_trial(make_result(), tmp_path / "c.rrd", include_robot=False)
    assert not any(e.startswith("/series/adaptive") for (e, _) in read(a))
    ids = [RrdReader(p).recordings()[0].recording_id for p in (a, b, c)]
    assert ids[0] == ids[1] != ids[2]
    if _rerun_cli() is not None:
        same = subprocess.run([_rerun_cli(), "rrd", "compare", str(a), str(b)], capture_output=True, text=True, timeout=60)
        assert same.returncode == 0, same.stdout + same.stderr


def test_failed_recording_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "t.rrd"
    target.write_bytes(b"previous")
    result = make_result()
    bad = result.snapshots[3]
    result.snapshots[3] = dataclasses.replace(bad, surface_c=np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="surface_c"):
        viz.record_trial(result, target, include_robot=False)
    assert target.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["t.rrd"]


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"path": "x.txt"}, "path"),
        ({"path": "x.rrd", "snapshot_rate_hz": 0.0}, "snapshot_rate_hz"),
        ({"path": "x.rrd", "jpeg_quality": 0}, "jpeg_quality"),
        ({"path": "x.rrd", "temperature_range": (50.0, 20.0)}, "temperature_range"),
        ({"path": "x.rrd", "connect": 5}, "connect"),
        ({"path": "x.rrd", "spawn": "yes"}, "spawn"),
    ],
)
def test_bad_arguments_are_rejected_before_anything_is_written(tmp_path, monkeypatch, kwargs, name):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ParameterError, match=name):
        viz.record_trial(make_result(), include_robot=False, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_result_without_series_is_rejected(tmp_path):
    with pytest.raises(ParameterError, match="result"):
        viz.record_trial(object(), tmp_path / "t.rrd")
    result = make_result()
    result.series["time_s"] = result.series["time_s"][::-1].copy()
    with pytest.raises(ParameterError, match="time_s"):
        viz.record_trial(result, tmp_path / "t.rrd")
    assert list(tmp_path.iterdir()) == []


def _rerun_cli() -> str | None:
    venv_bin = Path(os.sys.executable).parent / "rerun"
    return str(venv_bin) if venv_bin.is_file() else shutil.which("rerun")


def test_rerun_rrd_verify_accepts_the_recording(recorded):
    _, path, _ = recorded
    assert _rerun_cli() is not None, "rerun-sdk (a declared dependency) installs the rerun command"
    out = subprocess.run([_rerun_cli(), "rrd", "verify", "--check-footers", "true", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr


# ---------------------------------------------------------------------------------------------- streaming


def test_streaming_recorder_rejects_a_bad_snapshot_without_logging_it(tmp_path, toy_model):
    result = make_result(drop=())
    path = tmp_path / "live.rrd"
    recorder = viz.TrialRecorder(result.config, path, robot_model=toy_model)
    assert recorder.temperature_range_c == (21.0, 55.0)  # initial temperature .. target + 5 K
    snaps = result.snapshots
    assert recorder.snapshot(snaps[0])
    with pytest.raises(ParameterError, match="qpos"):
        recorder.snapshot(dataclasses.replace(snaps[1], qpos=np.zeros(6)))
    with pytest.raises(ParameterError, match="time_s"):
        recorder.snapshot(snaps[0])  # not after the last logged one
    for sn in snaps[2:]:
        assert recorder.snapshot(sn)
    assert not path.exists()  # only a temporary file until close()
    assert recorder.close(result) == path
    with pytest.raises(ParameterError, match="closed"):
        recorder.snapshot(snaps[-1])
    data = read(path)
    want = [sn.time_s for sn in snaps if sn is not snaps[1]]
    for entity in ("/world/specimen/surface", "/world/robot/l2", "/world/camera/image/spot", "/section/temperature"):
        np.testing.assert_allclose(times_s(data[(entity, False)]), want, atol=1e-9, err_msg=entity)
    assert [p.name for p in tmp_path.iterdir()] == ["live.rrd"]


def test_streaming_recorder_disabled_and_aborted(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = make_result()
    off = viz.TrialRecorder(result.config)
    assert not off.enabled and not off.snapshot(result.snapshots[0]) and off.close(result) is None
    with pytest.raises(RuntimeError, match="stop"):
        with viz.TrialRecorder(result.config, tmp_path / "x.rrd", include_robot=False) as rec:
            rec.snapshot(result.snapshots[0])
            raise RuntimeError("stop")
    assert list(tmp_path.iterdir()) == []


def test_the_panda_is_drawn_from_its_mujoco_model(tmp_path):
    model = robot_module.load_model()
    result = make_result(snap_every=100, drop=())
    data = read(viz.record_trial(result, tmp_path / "p.rrd", robot_model=model))
    links = [f"/world/robot/panda_link{i}" for i in range(1, 8)] + ["/world/robot/panda_hand"]
    for entity in links:
        assert len(times_s(data[(entity, False)])) == len(result.snapshots), entity
    # Each link's STL is drawn once, with all its vertices (collision and visual copies share it).
    meshes = [e for (e, st) in data if st and e.startswith("/world/robot/panda_link1/geom_")]
    assert len(meshes) == 1
    verts = column(data[(meshes[0], True)], "Mesh3D:vertex_positions")[0]
    mesh_id = int(model.geom_dataid[int(meshes[0].rsplit("_", 1)[1])])
    assert len(verts) == int(model.mesh_vertnum[mesh_id]) > 100
    assert not any(e.startswith("/world/robot/fixtures/") and "specimen" in e for (e, _) in data)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_viewer_fails_at_once_with_one_line(tmp_path):
    """--connect with nothing listening: a ViewerError naming the URL, before anything is written,
    within the connect timeout (not Rerun's endless retries)."""
    import time

    result = make_result(snap_every=150, drop=())
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    t0 = time.monotonic()
    with pytest.raises(ViewerError, match=url.replace("+", r"\+")) as err:
        viz.record_trial(result, tmp_path / "t.rrd", connect=url, include_robot=False)
    assert time.monotonic() - t0 < 5.0 and "\n" not in str(err.value)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ViewerError, match="--connect"):
        viz.open_recorder(result.config, viz.ViewerOptions(connect=url))


def test_spawn_without_a_display_fails_at_once(monkeypatch):
    import time

    from lasertwin.apps.viz import viewer

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    t0 = time.monotonic()
    with pytest.raises(ViewerError, match="--spawn: no display"):
        viz.TrialRecorder(make_result().config, spawn=True, connect=url, include_robot=False)
    assert time.monotonic() - t0 < 3.0


@pytest.mark.parametrize("url", ["localhost:9876", "http://127.0.0.1:9876/proxy", "rerun+http://:9876/proxy",
                                 "rerun+http://127.0.0.1:99999/proxy", "rerun+http://127.0.0.1:9876/other", "",
                                 "rerun+http://127.0.0.1:98 76/proxy"])
def test_malformed_connect_url_is_rejected_before_any_trial(url):
    parser = argparse.ArgumentParser()
    viz.add_viewer_args(parser)
    with pytest.raises(ParameterError, match="connect"):
        viz.viewer_options(parser.parse_args(["--connect", url]))


def test_connect_streams_to_a_listening_server(tmp_path, monkeypatch, recwarn):
    monkeypatch.chdir(tmp_path)
    server = rr.RecordingStream("lasertwin-test-server", send_properties=False)
    url = server.serve_grpc(grpc_port=_free_port())
    try:
        assert viz.record_trial(make_result(snap_every=150), connect=url, include_robot=False) is None
    finally:
        server.disconnect()
    assert not [w for w in recwarn if "lasertwin.apps.viz" in str(w.message)]
    assert list(tmp_path.iterdir()) == []  # streaming only: no file


def _views(path: Path) -> dict[str, list[str]]:
    """view name -> [class, origin] of the file's blueprint."""
    reader = RrdReader(path)
    out = {}
    for chunk in reader.stream(store=reader.blueprints()[0]):
        b = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in b.schema.names:
            out[b.column("ViewBlueprint:display_name").to_pylist()[0][0]] = [
                b.column("ViewBlueprint:class_identifier").to_pylist()[0][0],
                b.column("ViewBlueprint:space_origin").to_pylist()[0][0]]
    return out


def test_default_blueprint_lays_out_the_views(recorded, tmp_path):
    _, path, _ = recorded
    views = _views(path)
    kinds = sorted((k, o) for k, o in views.values())
    want = [("2D", "section"), ("2D", "world/camera/image"), ("3D", "world"), ("3D", "world"),
            ("TextDocument", "notes/config"), ("TextDocument", "notes/legend")]
    want += [("TimeSeries", f"series/{o}") for o in ("adaptive", "error", "focus", "frame_age", "intensity", "laplacian",
                                                     "saturation", "spot_radius", "temperature")]
    assert kinds == sorted(want)
    assert any("close-up" in name for name in views)
    pi = viz.record_trial(make_result(controller="pi"), tmp_path / "pi.rrd", include_robot=False)
    assert "series/adaptive" not in [o for _, o in _views(pi).values()]


def test_every_entity_is_in_a_view(recorded):
    """No data is left out of the default layout: each logged entity is under some view's origin."""
    _, path, data = recorded
    origins = {"/" + o for _, o in _views(path).values()}
    for entity, _ in data:
        assert any(entity == o or entity.startswith(o + "/") for o in origins), entity


def test_series_come_first_and_chunks_are_few(recorded):
    """A viewer reads front to back: every series chunk before any snapshot chunk, and the
    snapshots compacted (at most two chunks per entity here, not one per log call)."""
    result, path, _ = recorded
    order = [(c.entity_path, c.is_static) for c in RrdReader(path).stream().to_chunks()]
    last_series = max(i for i, (e, st) in enumerate(order) if e.startswith("/series/") and not st)
    first_snapshot = min(i for i, (e, st) in enumerate(order) if not st and not e.startswith("/series/"))
    assert last_series < first_snapshot
    per_entity = defaultdict(int)
    for e, st in order:
        if not st:
            per_entity[e] += 1
    assert max(per_entity.values()) <= 2 and sum(per_entity.values()) < len(per_entity) + 3, per_entity


# ---------------------------------------------------------------------------------------------- region trials
def test_roi_recording_holds_region_path_heat_and_series(tmp_path):
    from PIL import Image

    from lasertwin.tasks.region.geometry import Region
    from lasertwin.apps.region.trial import REGION_BENCH, RegionConfig, RegionTaskConfig, region_grid, run_region_trial
    from lasertwin.tasks.spot import Profile

    region = Region.disc((0.0, 0.0), 2e-3)
    cfg = RegionConfig(bench=dataclasses.replace(REGION_BENCH, grid=region_grid(region, 2e-3, cell_m=5e-4)),
                       task=RegionTaskConfig(region=region, profile=Profile(target_c=40.0, ramp_s=0.5, hold_s=0.5),
                                             snapshot_period_s=0.25))
    res = run_region_trial(cfg)
    out = viz.record_region_trial(res, tmp_path / "roi.rrd", recording_id="roi-under-test")
    assert out == tmp_path / "roi.rrd" and [p.name for p in tmp_path.iterdir()] == ["roi.rrd"]
    got = read(out)
    for key in (("/world/region", True), ("/world/margin", True), ("/world/path", True), ("/roi/cem43", True)):
        assert key in got, key
    # one surface image per kept snapshot, decoding to the 0.1 mm raster of +-(2 + 2 + 3) mm
    blobs = column(got[("/roi/surface", False)], "EncodedImage:blob")
    assert len(blobs) == len(res.snapshots) == 4
    img = Image.open(io.BytesIO(bytes(np.asarray(blobs[0], dtype=np.uint8))))
    assert img.size == (141, 141)
    # the spot entity carries one point per tick at the measured spot
    assert times_s(got[("/world/spot", False)]).size == len(res.series["time_s"])
    assert len(times_s(got[("/series/roi/temperature/mean_true", False)])) == len(res.series["time_s"])
    # its own layout travels with it, and its series come before the images
    views = {o for _, o in _views(out).values()}
    assert {"world", "roi/surface", "roi/cem43", "notes/legend", "series/roi/temperature"} <= views
    order = [c.entity_path for c in RrdReader(out).stream().to_chunks()]
    assert max(i for i, e in enumerate(order) if e.startswith("/series/")) < order.index("/roi/surface")
    with pytest.raises(ParameterError):
        viz.record_region_trial(res, tmp_path / "roi.txt")
    with pytest.raises(ParameterError):
        viz.record_region_trial(object(), tmp_path / "x.rrd")


def test_scanner_recording_draws_the_path_within_frames(tmp_path):
    """The scanner method's recording holds its reference path within a frame every tenth tick,
    each the frame's samples, on the tissue plane (16 samples a frame: the fewest at which the
    planner's mirror check finds these rings followed under a 1 mm spot)."""
    from lasertwin.apps.region.trial import (REGION_BENCH, RegionConfig, RegionControllerConfig, RegionTaskConfig,
                                             run_region_trial)
    from lasertwin.apps.viz.region import SCAN_PATH_EVERY
    from lasertwin.control.region.scanplan import ScanPlanConfig
    from lasertwin.tasks.spot import Profile

    bench = dataclasses.replace(REGION_BENCH, safety=dataclasses.replace(REGION_BENCH.safety, enabled=False))
    cfg = RegionConfig(bench=bench, task=RegionTaskConfig(profile=Profile(target_c=30.0, ramp_s=0.3, hold_s=0.2),
                                                          snapshot_period_s=0.25),
                       controller=RegionControllerConfig(method="scanner", samples_per_frame=16, scan_plan=ScanPlanConfig(
                           patterns=("rings",), spot_radii_m=(1e-3,), rates_hz=(10.0,))))
    res = run_region_trial(cfg)
    got = read(viz.record_region_trial(res, tmp_path / "scan.rrd", recording_id="scan-under-test"))
    n = len(res.series["time_s"])
    assert times_s(got[("/world/scan", False)]).size == len(range(0, n, SCAN_PATH_EVERY))
    assert res.scan_path_m.shape == (n, 16, 2)


def test_the_recording_carries_its_version_and_full_config(recorded):
    import json

    from lasertwin import __version__
    from lasertwin.common.serial import from_dict

    result, _, data = recorded
    text = column(data[("/notes/config", True)], "TextDocument:text")[-1]
    text = text[0] if isinstance(text, list) else text
    meta = json.loads(text)
    assert meta["lasertwin_version"] == __version__
    back = from_dict(TrialConfig, meta["config"])
    assert back.bench.specimen == result.config.bench.specimen and back.bench.seed == result.config.bench.seed
    np.testing.assert_array_equal(back.bench.grid.x_edges_m, result.config.bench.grid.x_edges_m)


# ---------------------------------------------------------------------------------------------- keys


def test_camera_key_sits_above_every_ring_and_section_keys_side_by_side(tmp_path):
    """No label of the camera's key covers a ring or the spot at any time, even when the spot
    grows late to 2.5 times its median radius (as at the end of a hold), the key's rows are apart,
    and the section's two labels share a row, apart."""
    result = make_result()
    n = len(result.snapshots)
    snaps = [dataclasses.replace(sn, spot_radius_m=2e-3 if i < n - 2 else 5e-3) for i, sn in enumerate(result.snapshots)]
    path = viz.record_trial(dataclasses.replace(result, snapshots=snaps), tmp_path / "grow.rrd", include_robot=False)
    data = read(path)
    key = np.array(column(data[("/world/camera/image/key", True)], "Points2D:positions")[0])
    assert key.shape == (4, 2)
    ring_v = [p[1] for strips in column(data[("/world/camera/image/stencil", False)], "LineStrips2D:strips")
              for strip in strips for p in strip]
    spot_v = [p[1] for p in first(data[("/world/camera/image/spot", False)], "Points2D:positions")]
    rows = np.sort(key[:, 1])
    gap = float(np.min(np.diff(rows)))
    assert gap > 0 and rows[-1] + 0.5 * gap <= min(min(ring_v), min(spot_v))
    section = np.array(column(data[("/section/key", True)], "Points2D:positions")[0])
    assert section.shape == (2, 2) and section[0, 1] == section[1, 1]
    width = abs(section[1, 0] - section[0, 0]) * 2  # at 1/4 and 3/4 of the view
    assert abs(section[1, 0] - section[0, 0]) >= 0.45 * width


# ---------------------------------------------------------------------------------------------- live


def test_series_slices_rejoin_to_the_whole():
    s = make_result().series
    cuts = [0, 1, 57, 150, 151, N_TICKS]
    for key, col in s.items():
        parts = [viz.series.slice_rows(s, a, b)[key] for a, b in zip(cuts[:-1], cuts[1:])]
        np.testing.assert_array_equal(np.concatenate(parts), col)


def test_live_viewer_gets_the_series_as_the_run_goes(tmp_path, monkeypatch):
    """What a live viewer receives (its gRPC sink swapped for a file): series chunks of the first
    snapshots arrive before the last snapshot, and every sample exactly once by the end."""
    live = tmp_path / "live.rrd"
    monkeypatch.setattr(viz.viewer, "check_viewer", lambda url, timeout_s=None: None)
    monkeypatch.setattr(rr, "GrpcSink", lambda url: rr.FileSink(str(live)))
    result = make_result()
    rec = viz.TrialRecorder(result.config, connect="rerun+http://127.0.0.1:9/proxy", include_robot=False,
                            temperature_range=(20.0, 55.0))
    for snap in result.snapshots:
        rec.stream_series(result.series, int(round(snap.time_s / 0.01)))
        rec.snapshot(snap)
    assert rec.close(result) is None
    order = [(c.entity_path, c.is_static, c.to_record_batch()) for c in RrdReader(live).stream().to_chunks()]
    temporal = [(e, b) for e, st, b in order if not st]
    first_series = min(i for i, (e, _) in enumerate(temporal) if e == "/series/temperature/true")
    last_image = max(i for i, (e, _) in enumerate(temporal) if e == "/world/camera/image")
    assert first_series < last_image
    got = np.sort(np.concatenate([b.column("sim_time").cast("int64").to_numpy() for e, b in temporal
                                  if e == "/series/temperature/true"])) / 1e9
    np.testing.assert_allclose(got, result.series["time_s"], atol=1e-9)
