"""Contact laws: pure kernels, sub-models per slot, and their assembly."""
from refdem.contact.model import ContactModel, available_choices
from refdem.contact.submodels import SLOTS, SubModel

__all__ = ["ContactModel", "available_choices", "SLOTS", "SubModel"]
