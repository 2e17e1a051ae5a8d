"""A contact solve that goes non-finite (seen once in 40 closed-loop episodes: a hand driven hard
into the fruit task's scene) is undone and reported as an arm error, and the station goes on."""

import numpy as np
import pytest

from racer_real.errors import DeviceError, SimulationDivergedError
from racer_real.station import DrakeStation, load_scenario

DRAKE_MESSAGE = ("SceneGraph encountered a non-finite value (e.g., NaN or infinity) on a pose input port. "
                 "It came from the input associated with source id 11 and name 'plant'.")


class _FailsOnce:
    """Drake's simulator, except that its next AdvanceTo runs and then fails with `message`, as a
    diverged solve does (reproducing a real divergence needs a trained policy's exact motions)."""

    def __init__(self, simulator, message: str = DRAKE_MESSAGE):
        self._simulator, self._message, self._armed = simulator, message, True

    def __getattr__(self, name):
        return getattr(self._simulator, name)

    def AdvanceTo(self, t):
        self._simulator.AdvanceTo(t)
        if self._armed:
            self._armed = False
            raise RuntimeError(self._message)


def test_a_diverged_step_is_undone_and_the_station_goes_on(monkeypatch):
    station = DrakeStation(load_scenario(), task="pick_and_place_fruit", seed=0)
    station.reset(seed=0)
    v = station.plant.GetVelocities(station.plant_context).copy()
    v[-3:] = [0.0, 0.0, 1.0]  # the last free body flies upwards: the step would move it
    station.plant.SetVelocities(station.plant_context, v)
    before, t = station.plant.GetPositions(station.plant_context).copy(), station.context.get_time()
    real = station.simulator
    monkeypatch.setattr(station, "simulator", _FailsOnce(real))
    with pytest.raises(SimulationDivergedError, match="physics diverged .* the motion was undone") as caught:
        station.advance(0.2)
    assert isinstance(caught.value, DeviceError)  # the robot loop ends the episode as an arm error
    assert np.array_equal(station.plant.GetPositions(station.plant_context), before)
    assert station.context.get_time() == t and not station.plant.GetVelocities(station.plant_context).any()
    assert station.observe().rgb.shape[:2] == (480, 848)  # it still renders
    station.advance(0.1)  # and simulates on
    assert station.context.get_time() == pytest.approx(t + 0.1)
    monkeypatch.setattr(station, "simulator", _FailsOnce(real, "something else"))
    with pytest.raises(RuntimeError, match="something else"):  # other Drake errors are not swallowed
        station.advance(0.1)
