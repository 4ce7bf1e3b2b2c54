"""Compressed cage matrices (``core.compressed``): bytes and time of a frame's product, bind time.

    OPENBLAS_NUM_THREADS=1 python -m benchmarks.bench_compressed [--quick]

Per size (m points x an n-point lady cage, Cauchy–Green): the dense complex64
product ``C @ f`` and the compressed one, interleaved in one process, median
and minimum of many repeats ("warm": one after the other, so each finds what
the other left of its data in the caches; "cold": after reading 64 MB, as a
frame that follows other work), their stored bytes, and the bind with and
without compression (medians).  A size below ``MIN_ENTRIES`` is compressed
here anyway to show why bind leaves it dense (marked ``*``).  Then a P2P
Rigid playback frame at the paper's size with and without compression.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from benchmarks.bench_core import controls_inside, lady_cage, points_inside
from complex_deform.core import bind, compressed

SIZES = ((12321, 272), (4096, 24), (50176, 72), (12321, 72))


def _timed(func) -> float:
    start = time.perf_counter()
    func()
    return time.perf_counter() - start


def interleaved(funcs: dict, repeat: int, flush=None) -> dict:
    """Seconds of each function, called in turn ``repeat`` times (after ``flush`` if given)."""
    times = {name: [] for name in funcs}
    for _ in range(repeat):
        for name, func in funcs.items():
            if flush is not None:
                flush()
            times[name].append(_timed(func))
    return {name: (statistics.median(t), min(t)) for name, t in times.items()}


def forced(matrix, points):
    """``compress`` without its size threshold (what bind would do if it had none)."""
    saved = compressed.MIN_ENTRIES
    compressed.MIN_ENTRIES = 0
    try:
        return compressed.compress(matrix, points)
    finally:
        compressed.MIN_ENTRIES = saved


def run(quick: bool) -> None:
    repeat, binds = (40, 2) if quick else (200, 5)
    junk = np.ones(8 << 20)  # 64 MB, more than the L3 cache

    def flush():
        junk.sum()

    rng = np.random.default_rng(1)
    print(f"{'size (m x n, cage)':<22} {'dense med/min':>15} {'compr. med/min':>15} {'ratio':>6} "
          f"{'cold dense/compr.':>18} {'ratio':>6} {'MB dense/compr.':>16} {'bind s on/off':>14} {'max l1':>8}")
    for m, n in SIZES:
        cage = lady_cage(n)
        z = points_inside(cage, m)
        bind_times = interleaved({"on": lambda: bind("cauchy_green", cage, z),
                                  "off": lambda: bind("cauchy_green", cage, z, compress=False)}, binds)
        deformer = bind("cauchy_green", cage, z)
        C = deformer.matrix
        packed, mark = deformer.compressed, ""
        if packed is None:
            packed, mark = forced(C, z), "*"
        if packed is None:
            print(f"{m} x {n}: does not compress")
            continue
        f = (deformer.rest_targets * (1 + 0.05 * rng.normal(size=n))).astype(np.complex64)
        f -= f.mean()
        products = {"dense": lambda: C @ f, "compressed": lambda: packed.matvec(f)}
        warm = interleaved(products, repeat)
        cold = interleaved(products, max(10, repeat // 4), flush)
        error = compressed.row_errors(packed, C).max()
        label = f"{m} x {n} lady{mark}"
        (dm, dn), (cm, cn) = warm["dense"], warm["compressed"]
        print(f"{label:<22} {dm * 1e3:6.3f}/{dn * 1e3:6.3f} ms {cm * 1e3:6.3f}/{cn * 1e3:6.3f} ms {dm / cm:5.1f}x "
              f"{cold['dense'][0] * 1e3:7.3f}/{cold['compressed'][0] * 1e3:6.3f} ms {cold['dense'][0] / cold['compressed'][0]:5.1f}x "
              f"{C.nbytes / 1e6:7.2f}/{packed.nbytes / 1e6:6.2f} {bind_times['on'][0]:6.3f}/{bind_times['off'][0]:6.3f} "
              f"{error:8.1e}")
    print("* below MIN_ENTRIES: bind keeps it dense (compressed here only to show the trade)")

    cage = lady_cage()
    z = points_inside(cage, 12321)
    controls = controls_inside(cage, 26)
    rigid = {"on": bind("p2p_rigid", cage, z, controls), "off": bind("p2p_rigid", cage, z, controls, compress=False)}
    poses = [controls + 0.02 * np.exp(0.3j * k) for k in range(repeat + 1)]
    frames = {name: [] for name in rigid}
    for pose in poses:
        for name, deformer in rigid.items():
            frames[name].append(_timed(lambda: deformer.deform(pose)))
    on, off = (statistics.median(frames[k]) for k in ("on", "off"))
    print(f"P2P Rigid frame 12321 x 272, 26 controls: {off * 1e3:.2f} ms dense, {on * 1e3:.2f} ms compressed "
          f"(min {min(frames['off']) * 1e3:.2f} / {min(frames['on']) * 1e3:.2f} ms)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    run(parser.parse_args().quick)


if __name__ == "__main__":
    main()
