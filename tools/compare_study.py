#!/usr/bin/env python3
"""Compare a study folder's per-trial CSV series with the golden study, byte for byte.

    python tools/compare_study.py results/study                       # against tests/golden/study_trials.json
    python tools/compare_study.py results/study --reference /tmp/golden-study   # also a full per-column diff
    python tools/compare_study.py /tmp/golden-study --write           # rewrite the golden table (deliberately)

For each trial CSV (``trials/<tissue>_<k>.csv``) of the golden table the script reports
"identical" when the file's SHA-256 equals the golden one.  Otherwise it compares numerically,
column by column: against the golden per-column fingerprints (row count, NaN count, sum, sum of
squares, min, max, first and last value of the parsed CSV) and, with ``--reference DIR``, value by
value against that folder's CSV.  The CSVs hold 9 significant digits (``%.9g``), so a change in
the last bits of a double can move a value by one unit of the 9th digit: the numeric comparison
allows a relative 2e-8 (``--rtol``), far below any change of physics.

Exit status: 0 when every golden trial is byte-identical (or, with ``--numeric-ok``, equal within
the tolerance); 1 otherwise; 2 on bad input.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np

DEFAULT_GOLDEN = Path(__file__).resolve().parents[1] / "tests" / "golden" / "study_trials.json"
RTOL = 2e-8


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, encoding="utf-8") as fh:
        names = fh.readline().strip().split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: table[:, j] for j, name in enumerate(names)}


def fingerprint(column: np.ndarray) -> dict[str, float]:
    ok = np.isfinite(column)
    v = column[ok]
    return {
        "rows": int(column.size),
        "nan": int(column.size - v.size),
        "sum": float(v.sum()) if v.size else 0.0,
        "sumsq": float(np.dot(v, v)) if v.size else 0.0,
        "min": float(v.min()) if v.size else math.nan,
        "max": float(v.max()) if v.size else math.nan,
        "first": float(column[0]) if column.size else math.nan,
        "last": float(column[-1]) if column.size else math.nan,
    }


def _close(a: float, b: float, rtol: float, scale: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= rtol * max(abs(a), abs(b), scale)


def compare_fingerprints(got: dict[str, np.ndarray], want: dict[str, dict], rtol: float) -> list[str]:
    """Differences between a parsed CSV and golden fingerprints (empty: equal within ``rtol``)."""
    problems = []
    if list(got) != list(want):
        problems.append(f"columns differ: got {list(got)}, golden {list(want)}")
    for name, fp0 in want.items():
        if name not in got:
            continue
        fp = fingerprint(got[name])
        # sums over n values: allow n roundings of the scale of the column's largest value
        scale = max(abs(fp0["min"]) if math.isfinite(fp0["min"]) else 0.0, abs(fp0["max"]) if math.isfinite(fp0["max"]) else 0.0)
        for key, v0 in fp0.items():
            v = fp[key]
            if key in ("rows", "nan"):
                ok = v == v0
            elif key == "sum":
                ok = _close(v, v0, rtol, scale * max(fp0["rows"], 1))
            elif key == "sumsq":
                ok = _close(v, v0, 2 * rtol, scale * scale * max(fp0["rows"], 1))
            else:
                ok = _close(v, v0, rtol, 0.0)
            if not ok:
                problems.append(f"{name}.{key}: {v!r} vs golden {v0!r}")
    return problems


def compare_columns(got: dict[str, np.ndarray], ref: dict[str, np.ndarray], rtol: float) -> list[str]:
    """Value-by-value differences between two parsed CSVs (empty: equal within ``rtol``)."""
    problems = []
    for name, b in ref.items():
        a = got.get(name)
        if a is None:
            problems.append(f"{name}: missing")
            continue
        if a.shape != b.shape:
            problems.append(f"{name}: {a.size} rows vs {b.size}")
            continue
        if not np.array_equal(np.isnan(a), np.isnan(b)):
            problems.append(f"{name}: NaNs at other rows")
            continue
        ok = ~np.isnan(b)
        diff = np.abs(a[ok] - b[ok])
        tol = rtol * np.maximum(np.abs(b[ok]), np.abs(a[ok]))
        if np.any(diff > tol):
            k = int(np.argmax(diff - tol))
            rel = diff / np.maximum(np.abs(b[ok]), 1e-300)
            problems.append(f"{name}: max |diff| {diff.max():.3g}, max rel {rel.max():.3g} (e.g. {a[ok][k]!r} vs {b[ok][k]!r})")
    return problems


def golden_table(study_dir: Path, commit: str = "unknown") -> dict:
    trials = {}
    for path in sorted((study_dir / "trials").glob("*.csv")):
        cols = read_csv(path)
        trials[path.stem] = {"sha256": sha256(path), "columns": {k: fingerprint(v) for k, v in cols.items()}}
    return {
        "what": "SHA-256 and per-column fingerprints of the default study's trial CSVs (tools/compare_study.py; "
                "see tests/golden/README.md)",
        "git_commit": commit,
        "csv_format": "%.9g",
        "trials": trials,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study_dir", type=Path)
    parser.add_argument("--golden", type=Path, default=DEFAULT_GOLDEN)
    parser.add_argument("--reference", type=Path, default=None, help="a golden study folder for a value-by-value diff")
    parser.add_argument("--rtol", type=float, default=RTOL)
    parser.add_argument("--numeric-ok", action="store_true", help="exit 0 when every trial is equal within --rtol")
    parser.add_argument("--write", action="store_true", help="write the golden table from study_dir")
    parser.add_argument("--commit", default="unknown", help="with --write: the git commit that made the study")
    args = parser.parse_args(argv)
    if not (args.study_dir / "trials").is_dir():
        print(f"compare_study: error: {args.study_dir}/trials is not a folder", file=sys.stderr)
        return 2
    if args.write:
        table = golden_table(args.study_dir, args.commit)
        # no key sorting: the column order is part of the table
        args.golden.write_text(json.dumps(table, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {args.golden} ({len(table['trials'])} trials)")
        return 0
    try:
        golden = json.loads(args.golden.read_text(encoding="utf-8"))
    except FileNotFoundError:
        print(f"compare_study: error: golden table not found: {args.golden}", file=sys.stderr)
        return 2
    identical = numeric = 0
    failed = []
    for label, g in golden["trials"].items():
        path = args.study_dir / "trials" / f"{label}.csv"
        if not path.is_file():
            print(f"MISSING   {label}")
            failed.append(label)
            continue
        if sha256(path) == g["sha256"]:
            print(f"identical {label}")
            identical += 1
            continue
        got = read_csv(path)
        problems = compare_fingerprints(got, g["columns"], args.rtol)
        if args.reference is not None:
            problems += compare_columns(got, read_csv(args.reference / "trials" / f"{label}.csv"), args.rtol)
        if problems:
            print(f"DIFFERS   {label}: " + "; ".join(problems[:6]) + (" ..." if len(problems) > 6 else ""))
            failed.append(label)
        else:
            print(f"numeric   {label}: not byte-identical, every column equal within rtol {args.rtol:g}")
            numeric += 1
    extra = sorted(p.stem for p in (args.study_dir / "trials").glob("*.csv") if p.stem not in golden["trials"])
    if extra:
        print(f"note: trials not in the golden table: {', '.join(extra)}")
    n = len(golden["trials"])
    print(f"{identical}/{n} byte-identical, {numeric} equal within rtol {args.rtol:g}, {len(failed)} differ or missing "
          f"(golden from {golden.get('git_commit', 'unknown')[:12]})")
    if failed or (numeric and not args.numeric_ok):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
