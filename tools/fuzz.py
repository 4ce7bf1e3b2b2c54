"""Fuzz every method with random simple cages and query points (issue 8) and print a table.

    python tools/fuzz.py --cases 10000 [--seed 0] [--max-vertices 300] [--minutes M]

One row per (method, storage, invariant): failures, checks made, worst error relative to the
cage size.  Failures name a case; ``--replay INDEX`` reruns one and prints what failed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

# Small factorisations run faster on one BLAS thread, and a shared machine stays usable.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tests", "core"))
if ROOT not in sys.path:
    sys.path.insert(1, ROOT)

import fuzz_cases as fc  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-vertices", type=int, default=300)
    parser.add_argument("--minutes", type=float, default=None, help="stop early after this long")
    parser.add_argument("--replay", type=int, default=None, help="run one case and show its failures")
    args = parser.parse_args(argv)
    tally = fc.Tally()
    started = time.perf_counter()
    indices = [args.replay] if args.replay is not None else range(args.cases)
    for index in indices:
        fc.run_case(tally, args.seed, index, max_vertices=args.max_vertices)
        if args.minutes and time.perf_counter() - started > 60 * args.minutes:
            print(f"stopped after {args.minutes:g} minutes")
            break
    print(fc.table(tally))
    print(f"{time.perf_counter() - started:.0f} s")
    for key, where in sorted(tally.examples.items()):
        print(f"failures of {' / '.join(key)}: {'; '.join(where)}")
    return 1 if tally.failures else 0


if __name__ == "__main__":
    sys.exit(main())
