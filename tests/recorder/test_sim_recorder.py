"""The twin's scripted operator through the shared protocol: what lands in the store, and that
the actor's and the supervisor's data builders read it."""

import numpy as np

from racer_real.actor.data import samples_from_episodes as actor_samples
from racer_real.contracts import SceneBounds
from racer_real.dataset import Instructions, TransitionType, validate_episode
from racer_real.language.prompt import Assessment
from racer_real.recorder.protocol import recorded
from racer_real.supervisor.data import samples_from_episode as supervisor_samples

from recorder_support import TASK


def _kinds(episode):
    return [s.transition_type for s in episode.steps]


def test_demo_and_rollout_are_valid_episodes(recorded_store):
    store, demo_id = recorded_store
    assert all(validate_episode(store, e) == [] for e in store.episode_ids())
    demo = store.load(demo_id)
    assert demo.info.parent_id is None and demo.info.domain.value == "sim" and demo.info.goal
    assert demo.info.calibration_ref == "sim:ground_truth" and demo.info.scene_objects
    assert set(_kinds(demo)) == {TransitionType.EXPERT} and demo.steps[-1].action is None
    assert all(s.instructions == Instructions() for s in demo.steps)  # left to annotate
    progress = recorded(store)[TASK]
    assert list(progress) == [0] and progress[0].episode_id == demo_id and progress[0].slots == {0}


def test_rollout_is_prefix_mistake_recovery_rest(recorded_store):
    store, demo_id = recorded_store
    demo = store.load(demo_id)
    (child_id,) = [e for e in store.episode_ids() if e != demo_id]
    child = store.load(child_id)
    meta = child.info.meta["recorder"]
    assert child.info.parent_id == demo_id and meta["role"] == "perturbation"
    assert child.info.goal == demo.info.goal and child.info.seed == demo.info.seed
    kinds = _kinds(child)
    p = kinds.index(TransitionType.PERTURBATION)
    c = meta["keyframe_index"]
    assert p == c - 1  # the action from keyframe c-1 is replaced by the mistake
    expected_recovery = ([TransitionType.INTERMEDIATE, TransitionType.RECOVERY] if meta["kind"] == "grasp"
                         else [TransitionType.RECOVERY])
    assert kinds[p + 1:p + 1 + len(expected_recovery)] == expected_recovery
    rest = kinds[p + 1 + len(expected_recovery):]
    assert set(kinds[:p]) <= {TransitionType.EXPERT} and set(rest) <= {TransitionType.EXPERT}
    # the state after the mistake names what is wrong; the recovery action is the expert keyframe
    assert child.steps[p + 1].failure_reason.startswith("The gripper")
    expert = demo.keyframes()[c]
    recovery = child.steps[p + len(expected_recovery)].action
    np.testing.assert_array_equal(recovery.position, expert.position)
    mistake = child.steps[p].action
    assert np.linalg.norm(mistake.position - expert.position) >= 0.01 or meta["rotation_offset_deg"] >= 5
    # the prefix replays the demo: same actions, and the same scene gives the same arm states
    for a, b in zip(child.steps[:p], demo.steps[:p]):
        np.testing.assert_array_equal(a.action.to_array(), b.action.to_array())
        np.testing.assert_allclose(a.joint_positions, b.joint_positions, atol=1e-6)


def test_actor_and_supervisor_read_the_recording(recorded_store, tmp_path):
    store, demo_id = recorded_store
    episodes = list(store)
    for e in episodes:  # stand-in labels where annotate would write real ones
        store.update_annotations(e.episode_id, [Instructions(heuristic=f"move {i}", simple=f"move {i}", rich=f"go {i}")
                                                for i in range(len(e.steps))])
    episodes = list(store)
    acting = [s for e in episodes for s in e.steps
              if s.action is not None and s.transition_type is not TransitionType.PERTURBATION]
    samples = actor_samples(episodes, SceneBounds(), voxel_m=0.01)
    assert len(samples) == len(acting) and all(len(s.points) > 100 for s in samples)

    child = next(e for e in episodes if e.info.parent_id == demo_id)
    p = _kinds(child).index(TransitionType.PERTURBATION)
    by_step = {s.step_index: s for s in supervisor_samples(child, "rich", image_size=(64, 48))}
    assert by_step[p + 1].assessment is Assessment.FAILURE  # the state after the mistake
    assert child.steps[p + 1].failure_reason in by_step[p + 1].target
    assert by_step[p].assessment is not Assessment.FAILURE
