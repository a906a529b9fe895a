"""Contact laws: pure kernels, sub-models per slot, and their assembly."""
from refdem.contact.coefficients import Coefficient
from refdem.contact.model import ContactModel, available_choices
from refdem.contact.submodels import EVALUATION_ORDER, SLOTS, ScalarCohesion, SubModel, register

__all__ = ["ContactModel", "available_choices", "SLOTS", "EVALUATION_ORDER", "SubModel", "ScalarCohesion",
           "Coefficient", "register"]

# contact laws that live in their own modules register themselves on import
from refdem.contact import jkr  # noqa: E402,F401  (cohesion="jkr")
