"""Pictures of region trials: dose maps and the region mean against r(t)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write

__all__ = ["write_dose_png"]


def write_dose_png(result: Any, path: str | Path) -> Path:
    """A PNG: CEM43 surface map (log), the depth section's CEM43, the region mean against r(t)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm



    cfg = result.config
    c = cfg.region.centroid_m
    half = cfg.region.max_radius_m + cfg.margin_m + 3e-3
    x, y = result.surface_x_m, result.surface_y_m
    ix = np.abs(x - c[0]) <= half
    iy = np.abs(y - c[1]) <= half
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    dose = np.clip(result.cem43_surface_min[np.ix_(ix, iy)], 1e-3, None)
    im = ax.pcolormesh(x[ix] * 1e3, y[iy] * 1e3, dose.T, norm=LogNorm(vmin=1e-3, vmax=max(dose.max(), 1.0)),
                       cmap="inferno", shading="nearest")
    fig.colorbar(im, ax=ax, label="CEM43 [min]")
    out = cfg.region.outline_m()
    ax.plot(out[:, 0] * 1e3, out[:, 1] * 1e3, "c-", lw=1, label="region")
    if cfg.region.kind == "disc":
        th = np.linspace(0, 2 * np.pi, 97)
        rr = cfg.region.radius_m + cfg.margin_m
        ax.plot((c[0] + rr * np.cos(th)) * 1e3, (c[1] + rr * np.sin(th)) * 1e3, "c--", lw=1, label="margin")
    ax.contour(x[ix] * 1e3, y[iy] * 1e3, result.cem43_surface_min[np.ix_(ix, iy)].T, levels=[240.0], colors="w", linewidths=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"{cfg.specimen.name}: surface CEM43 (white: 240 min)")
    ax.legend(loc="lower right", fontsize=7)
    ax = axes[1]
    dd = np.clip(result.cem43_depth_min, 1e-3, None)
    im = ax.pcolormesh(result.depth_x_m * 1e3, result.depth_z_m * 1e3, dd.T,
                       norm=LogNorm(vmin=1e-3, vmax=max(dd.max(), 1.0)), cmap="inferno", shading="nearest")
    ax.contour(result.depth_x_m * 1e3, result.depth_z_m * 1e3, result.cem43_depth_min.T, levels=[240.0], colors="w", linewidths=1)
    ax.set_ylim(min(3.0, result.depth_z_m[-1] * 1e3), 0)
    fig.colorbar(im, ax=ax, label="CEM43 [min]")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("depth [mm]")
    ax.set_title("CEM43 in depth (section through the centre)")
    ax = axes[2]
    sr = result.series
    ax.plot(sr["time_s"], sr["reference_c"], "k--", lw=1, label="r(t)")
    ax.plot(sr["time_s"], sr["mean_true_c"], "C0", lw=1, label="region mean (true)")
    ax.fill_between(sr["time_s"], sr["mean_true_c"] - sr["sd_true_c"], sr["mean_true_c"] + sr["sd_true_c"],
                    color="C0", alpha=0.25, lw=0, label="+- SD")
    ax.plot(sr["time_s"], sr["margin_peak_c"], "C3", lw=0.8, label="peak beyond margin")
    ax.axhline(45.0, color="C3", ls=":", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("temperature [degC]")
    ax.set_title(f"P = {cfg.beam.power_w:g} W, hold RMSE {result.metrics['hold_rmse_mean_true_k']:.2f} K, "
                 f"SD {result.metrics['hold_sd_mean_k']:.2f} K", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()

    def write(tmp: str) -> None:
        fig.savefig(tmp, format="png", dpi=110)

    try:
        return atomic_write(path, write)
    finally:
        plt.close(fig)
