"""Shared fixtures: every physics test runs on every installed, usable backend."""
import pytest

import refdem

BACKENDS = refdem.list_backends()


@pytest.fixture(params=BACKENDS)
def backend(request):
    """Name of an installed backend; tests using it run once per backend."""
    return request.param
