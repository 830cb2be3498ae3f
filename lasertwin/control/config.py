"""Which controller a trial runs, and how it is configured: :class:`ControllerConfig`.

A trial's controller is a spec string (a built-in, ``adaptive``, ``pi`` or ``fixed``, or a plug-in
``path/to/file.py:Class`` / ``package.module:Class``; :mod:`lasertwin.control.plugins`), its
parameters, the plug-in's recorded source hash, and the built-ins' own settings, held together
so that one field of a trial config says everything about its law and a rerun rebuilds it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lasertwin.common import validate as check
from . import plugins
from .builtin import AdaptiveConfig, Controller, PIConfig

__all__ = ["ControllerConfig"]


@dataclass(frozen=True)
class ControllerConfig:
    """A trial's controller.

    Attributes:
        spec: "adaptive", "pi", "fixed", or a plug-in "path/to/file.py:Class" or
            "package.module:Class" (lasertwin.control.plugins; a class given here becomes its spec).
        params: the controller's parameters, sorted (key, value) pairs (built-ins: overrides of
            their config's fields; plug-ins: keywords of the class); a dict is accepted.
        sha256: the plug-in's source-file SHA-256 when it was resolved (the study fills it in);
            a trial refuses to run a file whose hash differs.
        adaptive, pi: the built-in laws' settings (lasertwin.control.builtin).
        fixed_intensity_w_per_m2: the open-loop request of the "fixed" controller, in [W/m^2]:
            12.1 kW/m^2 (d_f ~ 0.33 m) ends a nominal-gelatin trial at the 50 degC target
            (experiments/tune_controllers.py).
    """

    spec: str = "adaptive"
    params: tuple[tuple[str, Any], ...] = ()
    sha256: str | None = None
    adaptive: AdaptiveConfig = AdaptiveConfig()
    pi: PIConfig = PIConfig()
    fixed_intensity_w_per_m2: float = 12.1e3

    def __post_init__(self) -> None:
        desc = plugins.ControllerSpec.of(self.spec, self.params, self.sha256)
        object.__setattr__(self, "spec", desc.spec)
        object.__setattr__(self, "params", desc.params)
        check.positive("fixed_intensity_w_per_m2", self.fixed_intensity_w_per_m2, "W/m^2")

    @property
    def description(self) -> plugins.ControllerSpec:
        """The spec, parameters and hash as :mod:`lasertwin.control.plugins` records them."""
        return plugins.ControllerSpec(self.spec, self.params, self.sha256)

    def resolve(self) -> "ControllerConfig":
        """This config with the controller loaded and checked once (plug-in: its source hash
        recorded; :func:`lasertwin.control.plugins.resolve`); ControllerLoadError if it cannot be."""
        from dataclasses import replace

        desc = plugins.resolve(self.spec, self.params, self.sha256, adaptive=self.adaptive, pi=self.pi,
                               fixed_intensity_w_per_m2=self.fixed_intensity_w_per_m2)
        return replace(self, spec=desc.spec, params=desc.params, sha256=desc.sha256)

    def build(self) -> Controller:
        """A new controller (lasertwin.control.plugins.build; ControllerLoadError if a plug-in cannot
        be loaded or its file changed since ``sha256`` was recorded)."""
        return plugins.build(self.spec, self.params, self.sha256, adaptive=self.adaptive, pi=self.pi,
                             fixed_intensity_w_per_m2=self.fixed_intensity_w_per_m2)
