"""Shared fixtures: every physics test runs on every installed, usable backend."""
import pytest

import refdem

BACKENDS = refdem.list_backends()


@pytest.fixture(params=BACKENDS)
def backend(request):
    """Name of an installed backend; tests using it run once per backend."""
    return request.param


@pytest.fixture
def model_for(backend):
    """``model_for(rolling="cdt")``: the contact model with those choices in the backend's
    own conventions (ContactModel defaults on the reference, ContactModel.liggghts() on
    LIGGGHTS), so a physics test checks each backend as its users run it.  The conventions
    are asked for by name (:meth:`BackendBase.native_model`, what ``model="native"`` gives an
    experiment): an experiment's default model is the reference's on every backend, which
    LIGGGHTS cannot run, so without this the LIGGGHTS half of these tests would be skipped."""
    cls = type(refdem.get_backend(backend))
    return lambda **choices: cls.native_model(**choices)


def require(backend, sim):
    """Skip (naming what is missing) when ``backend`` cannot run ``sim``."""
    missing = refdem.get_backend(backend).supports(sim)
    if missing:
        pytest.skip(f"backend {backend!r} lacks " + "; ".join(missing))
