import numpy as np
import pytest

from racer_real.dataset import EpisodeStore

from recording import record_expert


@pytest.fixture(scope="session")
def fruit_station():
    from racer_real.station import DrakeStation, load_scenario

    return DrakeStation(load_scenario(), task="pick_and_place_fruit", seed=0)


@pytest.fixture(scope="session")
def fruit_demo(fruit_station, tmp_path_factory):
    """(store, episode) of one recorded expert demo: put a fruit in a container."""
    store = EpisodeStore(tmp_path_factory.mktemp("demos") / "store", create=True)
    episode_id = record_expert(fruit_station, store, seed=0)
    return store, store.load(episode_id)


@pytest.fixture()
def rng():
    return np.random.default_rng(0)
