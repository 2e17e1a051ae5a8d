import numpy as np
import pytest

from racer_real.errors import ConfigError
from racer_real.station import DrakeStation, load_scenario
from racer_real.tasks import ALL_TASKS, TRAIN_TASKS, get_task, resolve_tasks


@pytest.mark.parametrize("name", ALL_TASKS)
def test_every_task_builds_resets_and_describes_its_scene(name):
    station = DrakeStation(load_scenario(), task=name, seed=0)
    task = station.task
    goals = [v.goal for v in task.variations()]
    assert goals and len(set(goals)) == len(goals)
    objects = task.scene_objects(station)
    assert objects and all(o.name and o.colour for o in objects)
    for o in objects:
        assert np.all(np.isfinite(o.position))
    change = task.goal_change(station.variation, np.random.default_rng(0))
    assert change.new.target != change.original.target and change.utterance
    assert not station.task_success()
    assert station.expert_keyframes()


def test_unknown_task_names_the_closest():
    with pytest.raises(ConfigError, match="did you mean 'push_buttons'"):
        get_task("push_button")
    assert resolve_tasks("all") == TRAIN_TASKS


@pytest.mark.parametrize("name", ALL_TASKS)
def test_scene_is_at_rest_after_reset(name):
    """Objects spawned overlapping, or round ones balanced on a point, would drift by themselves."""
    station = DrakeStation(load_scenario(), task=name, seed=0)
    plant = station.plant
    for seed in (3, 7):
        station.reset(seed=seed)
        free = [plant.get_body(i) for i in plant.GetFloatingBaseBodies()]
        before = {b.name(): station.body_pose(b.name())[:3, 3] for b in free}
        station.advance(0.5)
        for body, p in before.items():
            moved = np.linalg.norm(station.body_pose(body)[:3, 3] - p)
            assert moved < 0.003, f"{name} seed {seed}: {body} moved {moved * 1000:.1f} mm on its own"
