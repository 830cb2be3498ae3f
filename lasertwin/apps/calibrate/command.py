"""``lasertwin calibrate``: arguments and handler."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lasertwin.exceptions import ParameterError
from .run import predictive_summary, run_calibration
from .spec import FIDELITIES, parse_calibration

__all__ = ["add_calibrate_arguments", "run_calibrate_from_args"]


def add_calibrate_arguments(parser: Any) -> None:
    """Arguments of ``lasertwin calibrate``."""
    parser.add_argument("config", help="calibration TOML file (see lasertwin.apps.calibrate.parse_calibration)")
    parser.add_argument("--out", default=None, help="output folder (default results/calibrate/<name>); resumes there")
    parser.add_argument("--logs", nargs="+", default=None, help="calibrate on these trial logs instead (lasertwin.apps.calibrate.triallog)")
    parser.add_argument("--tissue", default=None, help="the tissue of the --logs")
    parser.add_argument("--workers", type=int, default=None, help="parallel model runs (pyabc multicore)")
    parser.add_argument("--fidelity", choices=FIDELITIES, default=None, help="override the file's level")
    parser.add_argument("--generations", type=int, default=None, help="override the file's generations (extend a run)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar and no per-generation lines")
    parser.add_argument("--fresh", action="store_true",
                        help="clean --out of an earlier calibration first (by default the same one resumes, another is refused)")


def run_calibrate_from_args(args: Any) -> int:
    """``lasertwin calibrate``: 0 when done; a bad file or log raises a LaserTwinError first."""
    import tomllib
    from dataclasses import replace

    from lasertwin.common.files import read_text_file

    p = Path(args.config)
    text = read_text_file(p, "config", what="a calibration TOML file (UTF-8 text)")  # a regular file under the cap
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ParameterError("config", str(p), "a valid TOML file", str(err)) from None
    spec = parse_calibration(data, p.stem, p.parent)
    changes: dict[str, Any] = {}
    if args.logs:
        changes.update(target="logs", logs=tuple(args.logs), tissues=(args.tissue or spec.tissues[0],))
    for k in ("workers", "fidelity", "generations"):
        if getattr(args, k) is not None:
            changes[k] = getattr(args, k)
    spec = replace(spec, **changes) if changes else spec
    out = Path(args.out) if args.out else Path("results") / "calibrate" / spec.name
    res = run_calibration(spec, out, progress=not args.no_progress, fresh=args.fresh)
    print(f"posterior of {', '.join(spec.unknowns)} after {res.posterior.generations} generations, "
          f"{res.posterior.simulations} model runs (epsilon {res.posterior.epsilon:.3g}):")
    for r in res.summary:
        print(f"  {r['unknown']:<20} median {r['median']:.4g} {r['unit']}, 90 % CI [{r['q05']:.4g}, {r['q95']:.4g}] "
              f"(prior [{r['prior_low']:.4g}, {r['prior_high']:.4g}]; CI / prior width {r['width_vs_prior']:.2f})")
    for r in predictive_summary(spec, res.predictive):
        print(f"  {r['tissue']:<8} predicted mean RMSE {r['predicted_rmse_mean_k']:.2f} K, 90 % PI "
              f"[{r['pi90_low_k']:.2f}, {r['pi90_high_k']:.2f}]; paper {r['paper_rmse_mean_k']:.2f} K")
    print(f"{res.simulated_trials} simulated trials in {res.wall_time_s:.1f} s; wrote {out}/posterior.csv, "
          "posterior_summary.csv, posterior.png, predictive.csv, predictive_summary.csv, result.json")
    return 0
