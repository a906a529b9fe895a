"""Entry-point module of the built-in NumPy reference backend (``refdem`` group, ``numpy``)."""
from refdem.backend import hookimpl


@hookimpl
def refdem_register_backends():
    from refdem.reference.engine import NumpyBackend

    return [NumpyBackend]
