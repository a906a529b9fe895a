"""refdem's Numba backend (``backend="numba"``): the reference's physics, compiled with
Numba and run in parallel with ``prange``.  See :mod:`refdem_numba.backend`."""
__version__ = "0.1.0"
