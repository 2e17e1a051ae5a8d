"""Fixtures of the serving tests: a loopback endpoint and an in-process server."""

import pytest

from racer_real.serving import PolicyServer, ServerConfig
from serving_helpers import fixed_backend, free_port


@pytest.fixture
def endpoint() -> str:
    return f"tcp://127.0.0.1:{free_port()}"


@pytest.fixture
def server(endpoint):
    with PolicyServer(fixed_backend(), ServerConfig(bind=endpoint)) as srv:
        yield srv
