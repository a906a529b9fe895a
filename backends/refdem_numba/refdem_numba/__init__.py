"""refdem's Numba backend (``backend="numba"``); see :mod:`refdem_numba.backend`.

Threading: Numba's default layer is TBB where installed, but with the TBB of this Debian
machine the interpreter hangs at exit (``unload_tbb`` → ``tbb::finalize`` spins for ever
waiting for a worker; seen at the end of the test suite).  So OpenMP is put first.  GNU
OpenMP's default wait policy (spin a while, then sleep) is kept: on the dense 10,000-sphere
bed with 2 threads it gave 6.9 M particle-steps/s with ``OMP_WAIT_POLICY=ACTIVE`` and 3.3 M
with ``PASSIVE`` (threads woken from sleep every parallel region); ``ACTIVE`` collapses when
another program holds a core.  A user's own ``NUMBA_THREADING_LAYER`` wins.
"""
import os
import sys

os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")
if "numba" in sys.modules and "NUMBA_THREADING_LAYER" not in os.environ:  # imported before us
    sys.modules["numba"].config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
