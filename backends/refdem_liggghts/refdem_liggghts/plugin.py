"""Entry-point module (``refdem`` group, ``liggghts``)."""
from refdem.backend import hookimpl


@hookimpl
def refdem_register_backends():
    from refdem_liggghts.backend import LiggghtsBackend

    return [LiggghtsBackend]
