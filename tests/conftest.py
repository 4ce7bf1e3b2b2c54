"""Every test process (and the Blender processes tests start) runs BLAS on one thread, set before
NumPy loads: the matrices here are small, and on a machine busy with other work (a fuzz run, a
render) threaded BLAS waits on itself (a 40 s test file took over 10 minutes)."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
