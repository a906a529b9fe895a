"""LIGGGHTS backend for refdem (``backend="liggghts"``): the real LIGGGHTS-PUBLIC program
(Debian package ``liggghts``, 3.8.0) behind the refdem backend protocol."""
from refdem_liggghts.backend import LiggghtsBackend, find_binary

__all__ = ["LiggghtsBackend", "find_binary"]
