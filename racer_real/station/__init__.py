"""The Drake twin of the Panda + D455 station."""

from racer_real.station.scenario import DEFAULT_SCENARIO, Scenario, load_scenario
from racer_real.station.station import Attachment, DrakeStation

__all__ = ["DEFAULT_SCENARIO", "Attachment", "DrakeStation", "Scenario", "load_scenario"]
