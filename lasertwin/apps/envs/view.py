"""What the environments show: ``render_mode="rgb_array"`` pictures and Rerun recordings.

* :class:`SceneRenderer` renders the MuJoCo scene (arm, fibre, specimen, camera) offscreen with
  :class:`mujoco.Renderer` and puts the true surface temperature of the specimen beside it
  (inferno colour map, the colours of :mod:`lasertwin.apps.viz`).  Headless Linux needs an offscreen
  OpenGL: EGL (``MUJOCO_GL=egl``) or OSMesa (``MUJOCO_GL=osmesa``).  MuJoCo picks its GL back-end
  when it is first imported; :mod:`lasertwin.apps.envs` sets ``MUJOCO_GL=egl`` when there is no
  display and MuJoCo was not imported yet, and a renderer that cannot get a context raises an
  error that says which variable to set.  The fast bench has no arm: its picture is the surface
  map alone.
* :class:`EpisodeView` also records each episode into a Rerun file with
  :class:`lasertwin.apps.viz.TrialRecorder` (snapshots at 5 Hz, the series at the end).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.exceptions import LaserTwinError, ParameterError

__all__ = ["SceneRenderer", "EpisodeView", "RECORD_SNAPSHOT_PERIOD_S"]

#: Snapshot period of an episode's Rerun recording [s] (as the study's recordings).
RECORD_SNAPSHOT_PERIOD_S = 0.2


def _heat_rgb(surface_c: np.ndarray, range_c: tuple[float, float], height: int) -> np.ndarray:
    """The surface map (nx, ny) as an RGB image of ``height`` rows (nearest-neighbour)."""
    from lasertwin.apps.viz import colormap_rgb

    img = colormap_rgb(surface_c.T[::-1], range_c)  # y up
    rows = np.minimum((np.arange(height) * img.shape[0]) // height, img.shape[0] - 1)
    width = max(1, int(round(height * img.shape[1] / img.shape[0])))
    cols = np.minimum((np.arange(width) * img.shape[1]) // width, img.shape[1] - 1)
    return np.ascontiguousarray(img[rows][:, cols])


class SceneRenderer:
    """Offscreen pictures of a bench: the MuJoCo scene beside the true surface temperature.

    Args:
        height, width: size of the scene picture [px] (the heat map adds a square-ish panel).
        range_c: colour range of the heat map [degC].
    """

    def __init__(self, height: int = 240, width: int = 320, range_c: tuple[float, float] = (20.0, 60.0)) -> None:
        for name, v in (("height", height), ("width", width)):
            if isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= 2048:
                raise ParameterError(name, v, "an integer in [16, 2048] px")
        self.height, self.width, self.range_c = height, width, (float(range_c[0]), float(range_c[1]))
        self._renderer: Any = None
        self._model: Any = None

    def _open(self, model: Any) -> None:
        import mujoco

        try:
            self._renderer = mujoco.Renderer(model, self.height, self.width)
        except Exception as err:  # noqa: BLE001 - no GL context: say what to do
            gl = os.environ.get("MUJOCO_GL", "(unset: glfw, needs a display)")
            raise LaserTwinError(
                f"cannot render the MuJoCo scene offscreen with MUJOCO_GL={gl}: {type(err).__name__}: {err}; "
                "set MUJOCO_GL=egl (or osmesa) before Python imports mujoco or lasertwin") from None
        self._model = model
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = (0.45, 0.0, 0.25)
        cam.distance = 1.35
        cam.azimuth = 150.0
        cam.elevation = -22.0
        self._camera = cam

    def render(self, bench: Any) -> np.ndarray:
        """An (h, w, 3) uint8 picture of the bench now."""
        surface = bench.surface_temperature_c()
        heat = _heat_rgb(surface, self.range_c, self.height)
        robot = getattr(bench, "robot", None)
        if getattr(robot, "model", None) is None:  # the fast bench: no MuJoCo arm to draw
            return heat
        if self._renderer is None or self._model is not robot.model:
            self.close()
            self._open(robot.model)
        self._renderer.update_scene(robot.data, camera=self._camera)
        scene = self._renderer.render()
        return np.ascontiguousarray(np.concatenate([scene, heat], axis=1))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class _Episode:
    """What :class:`lasertwin.apps.viz.TrialRecorder.close` reads of a result."""

    def __init__(self, config: Any, series: dict[str, np.ndarray], status: str) -> None:
        self.config, self.series, self.status = config, series, status
        self.snapshots: list[Any] = []
        self.metrics: dict[str, float] = {}


class EpisodeView:
    """Rendering and recording of an environment's episodes (module docstring).

    Args:
        render_mode: None or "rgb_array".
        record: a ``.rrd`` path; episode ``i > 0`` goes to ``stem-i.rrd`` beside it (None: none).
    """

    COLUMNS = ("t_true_c", "reference_c", "t_measured_c", "reference_measured_c", "d_f_command_m", "d_f_actual_m",
               "i_delivered_w_per_m2", "spot_radius_m", "laplacian_k_per_m2", "frame_age_s")

    def __init__(self, render_mode: str | None, record: str | os.PathLike | None) -> None:
        self.render_mode = render_mode
        self.record = Path(record) if record is not None else None
        if self.record is not None and self.record.suffix != ".rrd":
            raise ParameterError("record", str(record), "a path ending in .rrd, or None")
        self._scene: SceneRenderer | None = None
        self._rec: Any = None
        self.episodes = 0
        self.paths: list[Path] = []

    def start(self, env: Any, config: Any) -> None:
        self._finish("reset")
        if self.record is None:
            return
        from lasertwin.apps.viz import TrialRecorder

        i = self.episodes
        path = self.record if i == 0 else self.record.with_name(f"{self.record.stem}-{i}.rrd")
        model = getattr(getattr(env.bench, "robot", None), "model", None)
        self._rec = TrialRecorder(config, path, robot_model=model, include_robot=model is not None)
        self._series: dict[str, list[float]] = {c: [] for c in ("time_s", *self.COLUMNS)}
        self._every = max(1, int(round(RECORD_SNAPSHOT_PERIOD_S / env.bench.frame_period_s)))
        self._k = 0
        self._config = config
        self._rec.snapshot(env.bench.snapshot())
        self.episodes += 1

    def step(self, env: Any, info: dict[str, Any], done: bool) -> None:
        if self._rec is None:
            return
        self._series["time_s"].append(float(info["time_s"]))
        for c in self.COLUMNS:
            v = info.get(c, math.nan)
            self._series[c].append(float(v) if v is not None else math.nan)
        self._k += 1
        if self._k % self._every == 0 and not done:
            self._rec.snapshot(env.bench.snapshot())
        if done:
            self._finish(info.get("status", "ok"))

    def _finish(self, status: str) -> None:
        if self._rec is None:
            return
        series = {k: np.array(v, dtype=np.float64) for k, v in self._series.items()}
        path = self._rec.close(_Episode(self._config, series, status))
        if path is not None:
            self.paths.append(path)
        self._rec = None

    def render(self, env: Any) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self._scene is None:
            t0 = float(getattr(env, "initial_c", 20.0))
            top = float(env.trial_config.task.profile.target_c) + 10.0
            self._scene = SceneRenderer(range_c=(math.floor(t0), math.ceil(max(top, t0 + 1.0))))
        return self._scene.render(env.bench)

    def close(self) -> None:
        self._finish("closed")
        if self._scene is not None:
            self._scene.close()
            self._scene = None
