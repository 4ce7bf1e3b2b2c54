"""Fuzz every method with random simple cages and query points (issue 8) and print a table.

    python tools/fuzz.py --cases 10000 [--start 0] [--seed 0] [--max-vertices 300] [--jobs 2] [--minutes M]

One row per (method, storage, invariant): failures, checks made, worst error relative to the
cage size.  Failures name a case; ``--replay INDEX`` reruns one and prints what failed.
Case ``i`` depends only on the seed and ``i``, so the table is the same for any ``--jobs``.
"""

from __future__ import annotations

import argparse
import multiprocessing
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

# Cases per task handed to a worker: small enough for steady progress lines.
BATCH = 50


def run_batch(task):
    seed, indices, max_vertices, deadline = task
    tally = fc.Tally()
    for index in indices:
        if deadline is not None and time.time() > deadline:
            break
        fc.run_case(tally, seed, index, max_vertices=max_vertices)
    return tally


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10000)
    parser.add_argument("--start", type=int, default=0, help="first case (a long run continued)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-vertices", type=int, default=300)
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--minutes", type=float, default=None, help="stop early after this long")
    parser.add_argument("--replay", type=int, default=None, help="run one case and show its failures")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    deadline = time.time() + 60 * args.minutes if args.minutes else None
    indices = [args.replay] if args.replay is not None else list(range(args.start, args.cases))
    tasks = [(args.seed, indices[i:i + BATCH], args.max_vertices, deadline)
             for i in range(0, len(indices), BATCH)]
    tally = fc.Tally()
    with multiprocessing.Pool(max(1, args.jobs)) as pool:
        for done in pool.imap_unordered(run_batch, tasks):
            tally.merge(done)
            print(f"{tally.cases} cases, {len(tally.failures)} failing checks, "
                  f"{time.perf_counter() - started:.0f} s", file=sys.stderr, flush=True)
            for key, where in sorted(done.examples.items()):  # at once: a long run can be cut short
                print(f"  failed {' / '.join(key)}: {'; '.join(where)}", file=sys.stderr, flush=True)
    if tally.cases < len(indices):
        print(f"stopped after {args.minutes:g} minutes")
    print(fc.table(tally))
    print(f"{time.perf_counter() - started:.0f} s")
    for key, where in sorted(tally.examples.items()):
        print(f"failures of {' / '.join(key)}: {'; '.join(where)}")
    return 1 if tally.failures else 0


if __name__ == "__main__":
    sys.exit(main())
