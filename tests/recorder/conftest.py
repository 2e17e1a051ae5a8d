"""One twin recording shared by the recorder tests: 1 demo + 1 perturbation of pick_and_place_fruit,
recorded in-process exactly as `record_demo --sim --seed 1` records demo 0 (seed 1: its first scene
is one the expert solves, so no retry is spent)."""

import pytest
from recorder_support import SEED, TASK

from racer_real.dataset import EpisodeStore
from racer_real.recorder.protocol import rng_for
from racer_real.recorder.sim import record_expert_episode


@pytest.fixture(scope="session")
def recorded_store(tmp_path_factory):
    from racer_real.station import DrakeStation, load_scenario

    store = EpisodeStore(tmp_path_factory.mktemp("recorder") / "store", create=True)
    station = DrakeStation(load_scenario(), task=TASK, seed=0)
    demo_id = record_expert_episode(station, store, perturbations=1, rng=rng_for(SEED, TASK, 0), demo_index=0)
    return store, demo_id
