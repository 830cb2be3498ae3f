"""Eq. 3's unknown intensity unit: does any reading of it order the tissues as the paper does?

The paper gives the adaptive law's initial coefficients (0.152, -0.288, 1) but not their units;
the twin reads I_peak in kW/m^2 (lasertwin/control/builtin.py).  Reading it as U = s kW/m^2 is
the same as multiplying the initial coefficients, the adaptation gains and the projection bounds
all by s (the coefficients then stay s times the kW/m^2 run's at every frame), so this runs the
default rig's study on the fast level at several s, through the study command a user would run,
and plots each tissue's mean RMSE and gelatin's over bone's against s.  This is to show, never to
fit: s is not a sourced unknown, and the default rig keeps kW/m^2.

    python experiments/eq3_unit.py --out results/eq3_unit [--docs]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from lasertwin.apps.study import PAPER_RIG, PAPER_RMSE_K, load_rig
from lasertwin.common.files import atomic_write, write_json

TISSUES = ("gelatin", "liver", "bone", "muscle")


def _vector(values, s: float) -> str:
    return "[" + ",".join(f"{v * s:.9g}" for v in values) + "]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/eq3_unit")
    ap.add_argument("--scales", nargs="+", type=float, default=[0.3, 0.5, 0.7, 1.0, 1.5])
    ap.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1))
    ap.add_argument("--docs", action="store_true", help="copy the picture to docs/img")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    adaptive = load_rig(PAPER_RIG).template.controller.adaptive
    rows = []
    for s in a.scales:
        folder = out / f"s_{s:g}"
        params = [f"{k}={_vector(getattr(adaptive, k), s)}" for k in ("initial", "gains", "lower", "upper")]
        cmd = [sys.executable, "-m", "lasertwin", "study", "--fidelity", "fast", "--record", "none", "--no-progress",
               "--workers", str(a.workers), "--out", str(folder), "--controller-params", *params]
        if not (folder / "summary.json").is_file():
            subprocess.run(cmd + ["--fresh"], check=True, stdout=subprocess.DEVNULL)
        summary = json.loads((folder / "summary.json").read_text())
        tissues = summary["tissues"]
        rows.append({"scale": s, **{t: tissues[t]["rmse_measured_k"]["mean"] for t in TISSUES},
                     **{f"{t}_overshoot_k": tissues[t]["error_structure"]["initial_overshoot_k"]["mean"] for t in TISSUES}})
    write_json(out / "table.json", rows)
    lines = ["| unit of I_peak | " + " | ".join(TISSUES) + " | gelatin / bone | gelatin's overshoot [K] |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['scale']:g} kW/m² | " + " | ".join(f"{r[t]:.2f}" for t in TISSUES)
                     + f" | {r['gelatin'] / r['bone']:.2f} | {r['gelatin_overshoot_k']:.1f} |")
    lines.append("| paper | " + " | ".join(f"{PAPER_RMSE_K[t][0]:.2f}" for t in TISSUES)
                 + f" | {PAPER_RMSE_K['gelatin'][0] / PAPER_RMSE_K['bone'][0]:.2f} | |")
    atomic_write(out / "table.md", lambda tmp: Path(tmp).write_text("\n".join(lines) + "\n"))
    print("\n".join(lines))
    _plot(rows, out / "eq3_unit.png")
    if a.docs:
        import shutil

        shutil.copyfile(out / "eq3_unit.png", Path("docs/img/reality_eq3_unit.png"))


def _plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = np.array([r["scale"] for r in rows])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    for t, c in zip(TISSUES, ("C0", "C1", "C2", "C3")):
        ax.plot(s, [r[t] for r in rows], "o-", color=c, label=f"{t} (twin)")
        ax.axhline(PAPER_RMSE_K[t][0], color=c, ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("unit of Eq. 3's I_peak [kW/m²]")
    ax.set_ylabel("mean RMSE [K] (dashed: paper)")
    ax.legend(fontsize=8)
    bx.plot(s, [r["gelatin"] / r["bone"] for r in rows], "o-", color="k", label="twin")
    bx.axhline(PAPER_RMSE_K["gelatin"][0] / PAPER_RMSE_K["bone"][0], color="r", ls="--", label="paper")
    bx.axhline(1.0, color="0.6", lw=0.8)
    bx.set_xscale("log")
    bx.set_xlabel("unit of Eq. 3's I_peak [kW/m²]")
    bx.set_ylabel("gelatin's RMSE / bone's")
    bx.legend(fontsize=8)
    fig.suptitle("default rig, fast level, 5 specimens per tissue: the intensity unit read as s kW/m²", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
