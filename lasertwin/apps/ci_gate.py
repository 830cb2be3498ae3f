"""CI's study gate: a study's RMSE table against the committed baseline.

    python -m lasertwin.apps.ci_gate results/ci-study                 # check (exit 0 pass, 1 fail, 2 bad input)
    python -m lasertwin.apps.ci_gate results/study --update           # rewrite the baseline (deliberately)

The baseline (``tests/golden/study_baseline.json``) holds the default study's RMSE table: per
tissue the mean camera-measured RMSE over its trials and each trial's RMSE, in [K], with the
version and git commit that made it.  A study folder fails the gate when

* it is not the baseline's study (other tissues, trial count, seed or controller);
* a tissue's mean RMSE passes the absolute bound ``max_rmse_k`` (default 3 K; the paper's worst
  tissue is 2.46 +- 0.20 K);
* a tissue's mean RMSE moves more than ``tolerance_k`` (default 0.05 K) from the baseline, in
  either direction: a twin that got better by accident has changed as much as one that got worse;
* a trial's RMSE differs from the baseline's by more than ``exact_k`` (default 1e-9 K): the golden
  regression.  The study is deterministic (seeded draws, fixed summation orders), so a rerun of
  the same code on another CPU or BLAS build moves an RMSE by ~1e-13 K (rounding in the last bits
  of double precision, not amplified by the stable closed loop); 1e-9 K leaves four orders of
  magnitude for that and still sees any change of physics or timing.  ``--no-exact`` checks only
  the 0.05 K band (for a deliberate change under review before its baseline is updated);
* a trial ran away or tripped the interlock.

A change of physics is then a deliberate update of the baseline (``--update``, with a note in the
commit), never a silent drift.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "DEFAULT_BASELINE",
    "TOLERANCE_K",
    "MAX_RMSE_K",
    "EXACT_K",
    "Finding",
    "baseline_from_summary",
    "check_summary",
    "main",
]

#: where the committed baseline lives, relative to the repository root (CI's working folder)
DEFAULT_BASELINE = Path("tests") / "golden" / "study_baseline.json"
#: largest move of a tissue's mean RMSE from the baseline [K]
TOLERANCE_K = 0.05
#: absolute bound on a tissue's mean RMSE [K]
MAX_RMSE_K = 3.0
#: golden-regression tolerance on each trial's RMSE [K] (module docstring: why)
EXACT_K = 1e-9
_STUDY_KEYS = ("tissues", "trials", "controller", "seed")


@dataclass(frozen=True)
class Finding:
    """One result of the gate: ``ok`` False fails it; ``what`` says which check and why."""

    ok: bool
    what: str


def _read_json(path: Path, what: str) -> dict[str, Any]:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} not found: {path}") from None


def baseline_from_summary(summary: dict[str, Any], commit: str = "unknown") -> dict[str, Any]:
    """The baseline table of a study's summary.json content."""
    tissues = {}
    for name, t in summary["tissues"].items():
        tissues[name] = {
            "rmse_measured_k_mean": t["rmse_measured_k"]["mean"],
            "rmse_measured_k_sd": t["rmse_measured_k"]["sd"],
            "trials": {x["label"]: x["rmse_measured_k"] for x in t["trials"]},
        }
    return {
        "what": "RMSE table of the default study (lasertwin study; python -m lasertwin.apps.ci_gate checks CI's "
                "study against it; update deliberately with --update, see tests/golden/README.md)",
        "lasertwin_version": summary.get("lasertwin_version", "unknown"),
        "git_commit": commit,
        "study": {k: summary["study"][k] for k in _STUDY_KEYS},
        "unit": "K",
        "tissues": tissues,
    }


def check_summary(
    summary: dict[str, Any],
    baseline: dict[str, Any],
    tolerance_k: float = TOLERANCE_K,
    max_rmse_k: float = MAX_RMSE_K,
    exact_k: float | None = EXACT_K,
) -> list[Finding]:
    """Every check of the gate on a study's summary (module docstring); ``exact_k`` None skips
    the per-trial golden comparison."""
    out: list[Finding] = []
    study = {k: summary.get("study", {}).get(k) for k in _STUDY_KEYS}
    want = baseline["study"]
    if study != want:
        return [Finding(False, f"not the baseline's study: {study} (baseline: {want})")]
    for name, base in baseline["tissues"].items():
        got = summary["tissues"].get(name)
        if got is None:
            out.append(Finding(False, f"{name}: missing from the study"))
            continue
        mean = got["rmse_measured_k"]["mean"]
        ref = base["rmse_measured_k_mean"]
        out.append(Finding(mean <= max_rmse_k, f"{name}: mean RMSE {mean:.4f} K vs the absolute bound {max_rmse_k:g} K"))
        move = mean - ref
        out.append(Finding(abs(move) <= tolerance_k,  # NaN fails
                           f"{name}: mean RMSE {mean:.4f} K, baseline {ref:.4f} K, moved {move:+.4f} K "
                           f"(allowed +-{tolerance_k:g} K)"))
        bad = int(got.get("runaways", 0)) + int(got.get("interlocks", 0))
        out.append(Finding(bad == 0, f"{name}: {got.get('runaways', 0)} runaways, {got.get('interlocks', 0)} interlock trips"))
        if exact_k is not None:
            trials = {x["label"]: x["rmse_measured_k"] for x in got["trials"]}
            worst, label = 0.0, ""
            for lab, r0 in base["trials"].items():
                d = abs(trials.get(lab, math.nan) - r0)
                if not d <= worst:
                    worst, label = d, lab
            out.append(Finding(
                worst <= exact_k,
                f"{name}: golden regression, largest per-trial RMSE change {worst:.3g} K"
                f"{' (' + label + ')' if label else ''} (allowed {exact_k:g} K; a deliberate change updates "
                f"the baseline: python -m lasertwin.apps.ci_gate DIR --update)",
            ))
    return out


def _git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lasertwin.apps.ci_gate", description=__doc__.splitlines()[0])
    parser.add_argument("study_dir", help="a study's output folder (holding summary.json)")
    parser.add_argument("--baseline", default=str(DEFAULT_BASELINE), help=f"baseline JSON (default {DEFAULT_BASELINE})")
    parser.add_argument("--tolerance-k", type=float, default=TOLERANCE_K, help="largest move of a mean RMSE [K]")
    parser.add_argument("--max-rmse-k", type=float, default=MAX_RMSE_K, help="absolute bound on a mean RMSE [K]")
    parser.add_argument("--exact-k", type=float, default=EXACT_K, help="golden tolerance on each trial's RMSE [K]")
    parser.add_argument("--no-exact", action="store_true", help="skip the per-trial golden comparison")
    parser.add_argument("--update", action="store_true", help="write the baseline from this study (deliberately)")
    args = parser.parse_args(argv)
    for name in ("tolerance_k", "max_rmse_k", "exact_k"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 0.0):
            print(f"ci_gate: error: --{name.replace('_', '-')}={value!r} is invalid: allowed a finite value >= 0 [K]",
                  file=sys.stderr)
            return 2
    try:
        summary = _read_json(Path(args.study_dir) / "summary.json", "study summary")
        if args.update:
            from lasertwin.common.files import write_json

            path = write_json(args.baseline, baseline_from_summary(summary, _git_commit()))
            print(f"wrote {path}")
            return 0
        baseline = _read_json(Path(args.baseline), "baseline")
    except (FileNotFoundError, json.JSONDecodeError, KeyError) as err:
        print(f"ci_gate: error: {err}", file=sys.stderr)
        return 2
    findings = check_summary(summary, baseline, args.tolerance_k, args.max_rmse_k, None if args.no_exact else args.exact_k)
    for f in findings:
        print(("ok   " if f.ok else "FAIL ") + f.what)
    failed = [f for f in findings if not f.ok]
    print(f"study gate: {'FAIL' if failed else 'OK'} ({len(findings) - len(failed)}/{len(findings)} checks passed; "
          f"baseline {args.baseline} from {baseline.get('git_commit', 'unknown')[:12]})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
