"""Pictures of region trials: dose maps and the region mean against r(t)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.common.files import atomic_write

__all__ = ["write_dose_png", "write_comparison_png"]


def write_dose_png(result: Any, path: str | Path) -> Path:
    """A PNG: CEM43 surface map (log), the depth section's CEM43, the region mean against r(t)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm



    cfg = result.config
    c = cfg.task.region.centroid_m
    half = cfg.task.region.max_radius_m + cfg.task.margin_m + 3e-3
    x, y = result.surface_x_m, result.surface_y_m
    ix = np.abs(x - c[0]) <= half
    iy = np.abs(y - c[1]) <= half
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    dose = np.clip(result.cem43_surface_min[np.ix_(ix, iy)], 1e-3, None)
    im = ax.pcolormesh(x[ix] * 1e3, y[iy] * 1e3, dose.T, norm=LogNorm(vmin=1e-3, vmax=max(dose.max(), 1.0)),
                       cmap="inferno", shading="nearest")
    fig.colorbar(im, ax=ax, label="CEM43 [min]")
    out = cfg.task.region.outline_m()
    ax.plot(out[:, 0] * 1e3, out[:, 1] * 1e3, "c-", lw=1, label="region")
    if cfg.task.region.kind == "disc":
        th = np.linspace(0, 2 * np.pi, 97)
        rr = cfg.task.region.radius_m + cfg.task.margin_m
        ax.plot((c[0] + rr * np.cos(th)) * 1e3, (c[1] + rr * np.sin(th)) * 1e3, "c--", lw=1, label="margin")
    ax.contour(x[ix] * 1e3, y[iy] * 1e3, result.cem43_surface_min[np.ix_(ix, iy)].T, levels=[240.0], colors="w", linewidths=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"{cfg.bench.specimen.name}: surface CEM43 (white: 240 min)")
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
    ax.set_title(f"P = {cfg.bench.beam.power_w:g} W, hold RMSE {result.metrics['hold_rmse_mean_true_k']:.2f} K, "
                 f"SD {result.metrics['hold_sd_mean_k']:.2f} K", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()

    def write(tmp: str) -> None:
        fig.savefig(tmp, format="png", dpi=110)

    try:
        return atomic_write(path, write)
    finally:
        plt.close(fig)


def write_comparison_png(cases: dict[str, dict[str, Any]], path: str | Path, *, radius_m: float = 5e-3,
                         margin_m: float = 2e-3, target_c: float = 50.0, title: str = "") -> Path:
    """The region figure: per tissue (rows) and method (column pairs), the true
    surface at the end of the hold and the disc's temperature histogram over time.

    Args:
        cases: ``{tissue: {method: npz}}``, each npz (or dict) with x_m, y_m, final_c, hist_t_s,
            hist (area fraction per bin of :data:`lasertwin.tasks.region.task.HISTOGRAM_EDGES_C`).
        path: the PNG to write (atomic).
        radius_m, margin_m: the disc and its margin, for the outlines [m].
        target_c: the hold's target [degC].
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lasertwin.tasks.region.task import HISTOGRAM_EDGES_C

    tissues = list(cases)
    methods = sorted({m for v in cases.values() for m in v}, key=lambda m: (m != "ring", m))
    fig, axes = plt.subplots(len(tissues), 2 * len(methods), figsize=(4.2 * 2 * len(methods), 3.3 * len(tissues)),
                             squeeze=False)
    th = np.linspace(0, 2 * np.pi, 97)
    half = radius_m + margin_m + 2.5e-3
    for r, tissue in enumerate(tissues):
        for c, method in enumerate(methods):
            d = cases[tissue].get(method)
            ax_map, ax_h = axes[r, 2 * c], axes[r, 2 * c + 1]
            if d is None:
                ax_map.axis("off")
                ax_h.axis("off")
                continue
            x, y = np.asarray(d["x_m"]), np.asarray(d["y_m"])
            ix, iy = np.abs(x) <= half, np.abs(y) <= half
            im = ax_map.pcolormesh(x[ix] * 1e3, y[iy] * 1e3, np.asarray(d["final_c"])[np.ix_(ix, iy)].T, cmap="inferno",
                                   vmin=target_c - 12, vmax=target_c + 6, shading="nearest")
            for rr, style in ((radius_m, "c-"), (radius_m + margin_m, "c--")):
                ax_map.plot(rr * 1e3 * np.cos(th), rr * 1e3 * np.sin(th), style, lw=0.8)
            ax_map.set_aspect("equal")
            note = f" ({d['note']})" if d.get("note") else ""
            ax_map.set_title(f"{tissue}, {method}: surface at the end{note} [degC]", fontsize=8)
            ax_map.tick_params(labelsize=7)
            fig.colorbar(im, ax=ax_map, fraction=0.046)
            t = np.asarray(d["hist_t_s"])
            h = np.asarray(d["hist"])
            e = HISTOGRAM_EDGES_C
            im2 = ax_h.pcolormesh(t, target_c + 0.5 * (e[1:] + e[:-1]), h.T, cmap="viridis", vmin=0.0, vmax=0.12,
                                  shading="nearest")
            for off in (-2.0, 2.0):
                ax_h.axhline(target_c + off, color="w", ls=":", lw=0.8)
            ax_h.set_ylim(target_c - 10, target_c + 10)
            ax_h.set_title(f"{tissue}, {method}: disc area per 0.25 K bin", fontsize=8)
            ax_h.set_xlabel("time [s]", fontsize=7)
            ax_h.tick_params(labelsize=7)
            fig.colorbar(im2, ax=ax_h, fraction=0.046)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()

    def write(tmp: str) -> None:
        fig.savefig(tmp, format="png", dpi=90)

    try:
        return atomic_write(path, write)
    finally:
        plt.close(fig)
