#!/usr/bin/env python3
"""Mutation score per module from ``mutmut results --all true`` (run inside the mutmut folder).

    mutmut results --all true | python tools/mutation_score.py [--equivalent FILE] [--json OUT]

Score = (killed + timeout) / (killed + timeout + survived + no tests), per module and in total;
``--equivalent FILE`` (one mutant name a line, ``#`` comments) removes the listed equivalent
mutants from the denominator and prints the score over the non-equivalent ones beside it.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter, defaultdict

KILLED = ("killed", "timeout")
COUNTED = ("killed", "timeout", "survived", "no tests")


def parse(lines):
    """mutant name -> status."""
    out = {}
    for line in lines:
        line = line.strip()
        if "__mutmut_" not in line or ":" not in line:
            continue
        name, _, status = line.rpartition(":")
        out[name.strip()] = status.strip()
    return out


def module_of(mutant: str) -> str:
    """'lasertwin.physics.safety.xǁInterlockǁcheck__mutmut_3' -> 'lasertwin.physics.safety'."""
    func = mutant.split("__mutmut_")[0]
    return func.rsplit(".", 1)[0]


def scores(status_by_mutant, equivalent=frozenset()):
    per = defaultdict(Counter)
    for name, status in status_by_mutant.items():
        mod = module_of(name)
        per[mod][status] += 1
        if name in equivalent and status in COUNTED and status not in KILLED:  # a survivor, not "not checked"
            per[mod]["equivalent"] += 1
    rows = {}
    total = Counter()
    for mod in sorted(per):
        c = per[mod]
        total.update(c)
        rows[mod] = dict(c)
    rows["total"] = dict(total)
    for c in rows.values():
        killed = sum(c.get(k, 0) for k in KILLED)
        counted = sum(c.get(k, 0) for k in COUNTED)
        c["score"] = killed / counted if counted else float("nan")
        rest = counted - c.get("equivalent", 0)
        c["score_non_equivalent"] = killed / rest if rest else float("nan")
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--equivalent", default=None, help="file of equivalent mutant names")
    parser.add_argument("--json", default=None, help="also write the table as JSON here")
    args = parser.parse_args(argv)
    status = parse(sys.stdin)
    eq = set()
    if args.equivalent:
        with open(args.equivalent, encoding="utf-8") as fh:
            eq = {line.split("#")[0].strip() for line in fh if line.split("#")[0].strip()}
    rows = scores(status, eq)
    print(f"{'module':<22} {'killed':>6} {'timeout':>7} {'survived':>8} {'no tests':>8} {'equiv':>5} {'score':>7} {'non-equiv':>9}")
    for mod, c in rows.items():
        print(f"{mod:<22} {c.get('killed', 0):>6} {c.get('timeout', 0):>7} {c.get('survived', 0):>8} "
              f"{c.get('no tests', 0):>8} {c.get('equivalent', 0):>5} {100 * c['score']:>6.1f}% {100 * c['score_non_equivalent']:>8.1f}%")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
