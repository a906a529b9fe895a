"""Named exceptions. Every message says what to change."""
from __future__ import annotations


class RefdemError(Exception):
    """Base class of every error refdem raises on purpose."""


class InvalidParameterError(RefdemError, ValueError):
    """A material, pair property or model option is outside its physical range."""


class UnknownChoiceError(InvalidParameterError):
    """A sub-model name or option value that does not exist; the message lists valid ones."""


class UnsupportedModelError(RefdemError):
    """A backend was asked for a sub-model, wall or feature it does not implement."""


class TimeStepTooLargeError(RefdemError, ValueError):
    """The time step is above the stability limit (the Rayleigh time of the smallest particle)."""


class OverlapError(RefdemError, ValueError):
    """Particles overlap each other where they must not (at creation or insertion)."""


class WallPenetrationError(RefdemError, ValueError):
    """A particle starts inside (overlapping) a wall."""


class NonFiniteStateError(RefdemError, FloatingPointError):
    """NaN or inf appeared in positions, velocities or forces during a step."""


class BackendNotFoundError(RefdemError, LookupError):
    """No installed and usable backend has that name."""


class BackendError(RefdemError, RuntimeError):
    """An external solver failed; the message carries its diagnostic output."""
