"""Errors of the campaign layer."""
from refdem.errors import InvalidParameterError


class StoreCorruptError(RuntimeError):
    """The run store (the SQLite file or an arrays file beside it) is damaged or not a store."""


class StoreKeyFormatError(StoreCorruptError):
    """The run store was written with an older format of run keys: its runs are intact but
    would not be found under the keys this refdem computes; ``scripts/rekey_store.py`` rewrites
    the keys without recomputing anything."""


class SpecError(InvalidParameterError):
    """A campaign spec is malformed; the message says what is valid."""


class CampaignStopped(BaseException):
    """Raised inside the coordinator when SIGINT/SIGTERM asks it to stop during a run that
    executes in the coordinator itself (serial executor).  A BaseException, like
    KeyboardInterrupt, so that the run's own error handling does not record it as a failure."""
