"""Errors of the campaign layer."""
from refdem.errors import InvalidParameterError


class StoreCorruptError(RuntimeError):
    """The run store (the SQLite file or an arrays file beside it) is damaged or not a store."""


class SpecError(InvalidParameterError):
    """A campaign spec is malformed; the message says what is valid."""


class CampaignStopped(Exception):
    """Raised inside the coordinator when SIGINT/SIGTERM asks it to stop."""
