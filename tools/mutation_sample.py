#!/usr/bin/env python3
"""Names of a deterministic sample of mutmut's mutants: every K-th mutant of each function.

    python tools/mutation_sample.py K lasertwin/loop/runner.py [more.py ...]   (run where pyproject.toml is)

mutmut numbers each function's mutants 1, 2, ... in source order; the sample keeps those whose
number is a multiple of K (all of them for K = 1), so it spreads over every function and line,
and the same source gives the same sample.  tools/mutation.sh uses it for ``MUTMUT_EVERY=K``.
"""

from __future__ import annotations

import sys
from pathlib import Path


def sample(path: str, every: int) -> list[str]:
    from mutmut.mutation.file_mutation import mutate_file_contents

    module = path[:-3].replace("/", ".")
    names = mutate_file_contents(path, Path(path).read_text(encoding="utf-8")).mutant_names
    return [f"{module}.{n}" for n in names if int(n.rpartition("__mutmut_")[2]) % every == 0]


def main(argv: list[str]) -> int:
    if len(argv) < 2 or not argv[0].isdigit() or int(argv[0]) < 1:
        print(__doc__, file=sys.stderr)
        return 2
    every = int(argv[0])
    for path in argv[1:]:
        for name in sample(path, every):
            print(name)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
