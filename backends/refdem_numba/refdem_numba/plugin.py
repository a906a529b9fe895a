"""Entry-point module (``refdem`` group, ``numba``).

Listing the backend must not import numba (the hook spec says listing is cheap), so the
backend class lives in a module that imports numba only when a run starts."""
from refdem.backend import hookimpl


@hookimpl
def refdem_register_backends():
    from refdem_numba.backend import NumbaBackend

    return [NumbaBackend]
