import pytest

from racer_real.station import DrakeStation, load_scenario


@pytest.fixture(scope="module")
def empty_station():
    """A station with no task: the arm, the table and the camera (built once per test module)."""
    return DrakeStation(load_scenario(), task=None, seed=0)
