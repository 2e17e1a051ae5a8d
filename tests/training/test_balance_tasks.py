"""Training data: task balancing, far-target, correction and ask-for-help repeats reuse the rarer samples,
never copy them; an augmented episode's replayed expert steps can be left to its demo."""

import types

import numpy as np
import pytest

from racer_real.contracts import Waypoint
from racer_real.dataset.schema import TransitionType
from racer_real.training.data import ImitatedStep, balance_tasks, repeat_corrections, repeat_far_targets, repeat_help


def test_balance_tasks_repeats_the_rarer_tasks_by_the_rounded_ratio():
    items = [object() for _ in range(15)]
    tasks = ["shelf"] * 10 + ["buttons"] * 3 + ["drawer"] * 2
    balanced = balance_tasks(items, tasks)
    # shelf x1 (10), buttons x round(10/3) = 3 (9), drawer x5 (10); the same objects, not copies.
    assert len(balanced) == 29
    assert [sum(b is i for b in balanced) for i in items] == [1] * 10 + [3] * 3 + [5] * 2


def test_balance_tasks_leaves_one_task_alone_and_rejects_mismatched_names():
    items = list(range(4))
    assert balance_tasks(items, ["drawer"] * 4) == items
    with pytest.raises(ValueError, match="4 items but 3 task names"):
        balance_tasks(items, ["drawer"] * 3)


def _step_to(target_xyz, gripper_xyz=(0.3, 0.0, 0.5), transition=TransitionType.EXPERT) -> ImitatedStep:
    X_BaseEE = np.eye(4)
    X_BaseEE[:3, 3] = gripper_xyz
    action = Waypoint(position=target_xyz, quat_xyzw=(1.0, 0.0, 0.0, 0.0), gripper_open=True, ignore_collision=False)
    step = types.SimpleNamespace(X_BaseEE=X_BaseEE, action=action, transition_type=transition)
    return ImitatedStep(step, "goal", "instruction", "task")


def test_far_targets_are_the_approaches_across_the_table_not_the_lifts():
    steps = [_step_to((0.3, 0.0, 0.1)),  # straight down 40 cm: a descent, starts right above its target
             _step_to((0.45, 0.02, 0.5)),  # 15 cm across the table: the approach to the next object
             _step_to((0.35, 0.05, 0.2))]  # 7 cm across: under the 8 cm line
    items = ["down", "across", "near"]
    assert repeat_far_targets(items, steps, 3, 0.08) == ["down", "across", "across", "across", "near"]
    assert repeat_far_targets(items, steps, 3, 0.05) == ["down"] + ["across"] * 3 + ["near"] * 3
    assert repeat_far_targets(items, steps, 1, 0.08) == items
    with pytest.raises(ValueError, match="3 items but 2 steps"):
        repeat_far_targets(items, steps[:2], 3, 0.08)


def test_corrections_are_the_recovery_and_intermediate_steps_only():
    steps = [_step_to((0.3, 0.0, 0.1)), _step_to((0.32, 0.0, 0.5), transition=TransitionType.RECOVERY),
             _step_to((0.3, 0.0, 0.6), transition=TransitionType.INTERMEDIATE),
             _step_to((0.3, 0.0, 0.2), transition=TransitionType.PERTURBATION)]
    items = ["expert", "recovery", "back off", "mistake"]
    assert repeat_corrections(items, steps, 3) == ["expert"] + ["recovery"] * 3 + ["back off"] * 3 + ["mistake"]
    assert repeat_corrections(items, steps, 1) == items
    with pytest.raises(ValueError, match="4 items but 3 steps"):
        repeat_corrections(items, steps[:3], 2)


@pytest.mark.parametrize("balance, far, corrections", [(False, 1, 1), (True, 1, 1), (True, 3, 1), (False, 1, 3)])
def test_actor_data_without_samples_counts_the_same_and_decodes_nothing(store, balance, far, corrections, tmp_path):
    from racer_real.training.data import load_split
    from racer_real.training.pipeline import ActorData
    from racer_real.training.recipe import load_recipe

    from training_support import write_recipe

    recipe = load_recipe(write_recipe(tmp_path, "count", balance_tasks=balance, far_target_repeats=far,
                                      recovery_repeats=corrections))
    full = ActorData.build(load_split(store, recipe), recipe.actor(), recipe)
    split = load_split(store, recipe)
    counted = ActorData.build(split, recipe.actor(), recipe, samples=False)  # the supervisor part's data
    assert counted.train_count == full.train_count == len(full.train) and not counted.train and not counted.val
    assert len(counted.val_steps) == len(full.val_steps)
    assert not any("arrays" in vars(step.images) for e in split.train + split.validation for step in e.steps)
    # building the samples leaves no decoded image behind either: the samples hold what they need
    assert not any("arrays" in vars(s.step.images) for s in full.train_steps)
    if corrections > 1:  # the store's recoveries come up `corrections` times, the same samples
        recoveries = [s for s in full.train_steps if s.step.transition_type is TransitionType.RECOVERY]
        assert recoveries and full.train_count == len(full.train_steps) + (corrections - 1) * len(recoveries)
        assert len({id(sample) for sample in full.train}) == len(full.train_steps)


def test_repeat_help_repeats_only_the_catastrophic_samples():
    class Sample:
        def __init__(self, ask_for_help):
            self.ask_for_help = ask_for_help

    samples = [Sample(False), Sample(True), Sample(False), Sample(True)]
    assert repeat_help(samples, 1) == samples
    repeated = repeat_help(samples, 3)
    assert len(repeated) == 8 and [sum(r is s for r in repeated) for s in samples] == [1, 3, 1, 3]


@pytest.mark.parametrize("once", [False, True])
def test_expert_steps_of_an_augmented_episode_are_imitated_once_when_its_demo_is_there(once, tmp_path):
    import dataclasses

    from racer_real.training.data import imitated_steps
    from racer_real.training.recipe import load_recipe

    from training_support import episode, write_recipe

    recipe = load_recipe(write_recipe(tmp_path, "once", expert_steps_once=once))
    demo = dataclasses.replace(episode(2, "grasp_cube"), episode_id="episode_000002")  # above, down, grasp
    child = episode(3, "grasp_cube")  # above, perturbation, recovery, grasp
    child = dataclasses.replace(child, info=dataclasses.replace(child.info, parent_id=demo.episode_id),
                                episode_id="episode_000007")
    kinds = [s.step.transition_type.value for s in imitated_steps([demo, child], recipe)]
    assert kinds == ["expert"] * 3 + (["recovery"] if once else ["expert", "recovery", "expert"])
    # an augmented episode whose demo is elsewhere (a store of augmentations only) keeps all its steps
    assert len(imitated_steps([child], recipe)) == 3


def test_a_stage_two_that_refines_the_approaches_trains_on_those_only(store, tmp_path):
    import dataclasses

    from racer_real.actor.data import is_approach
    from racer_real.training import data as training_data
    from racer_real.training.data import imitated_steps, load_split
    from racer_real.training.recipe import load_recipe

    from training_support import write_recipe

    recipe = load_recipe(write_recipe(tmp_path, "approaches"))
    config = recipe.actor()
    steps = imitated_steps(load_split(store, recipe).train, recipe)
    approaches = [s for s in steps if s.step.gripper_open and is_approach(s.action.position, s.step.X_BaseEE, 0.08)]
    # home -> above the cube is one; the descents and grasps are not, nor a closed gripper's moves
    assert 0 < len(approaches) < len(steps)

    def stage_two(refine_m, tilt_deg=180.0, closed=False, below_width_m=0.0):
        return dataclasses.replace(config, bounds_lower=(-0.3,) * 3, bounds_upper=(0.3,) * 3,
                                   refine_open_approaches_m=refine_m, refine_max_tilt_deg=tilt_deg,
                                   refine_closed_moves=closed, refine_closed_below_width_m=below_width_m)

    def crops(steps, refiner):
        return training_data.stage_two_samples(steps, config, refiner)

    every = crops(steps, stage_two(0.0))
    only = crops(steps, stage_two(0.08))
    assert len(every) == len(steps) and len(only) == len(approaches)
    picked = [s for s, step in zip(every, steps) if any(step is a for a in approaches)]
    assert all(np.array_equal(a.target.position, b.target.position) for a, b in zip(only, picked))
    # The same approach carrying something (gripper closed) is stage one's: the grasp set its yaw.
    carrying = dataclasses.replace(approaches[0], step=dataclasses.replace(approaches[0].step, gripper_open=False))
    assert crops([carrying], stage_two(0.08)) == []
    assert len(crops([carrying], stage_two(0.0))) == 1
    # With refine_closed_moves every move of a closed gripper is stage two's too (carries, presses).
    assert len(crops([carrying], stage_two(0.08, closed=True))) == 1
    assert len(crops(steps, stage_two(0.08, closed=True))) == len(approaches)  # the test store's
    # steps all start open (touch and grasp the cube): the descents and grasps are still not refined
    # With refine_closed_below_width_m only an empty gripper's moves (a press), not a held object's.
    def held(width_m):
        return dataclasses.replace(carrying, step=dataclasses.replace(carrying.step, gripper_width_m=width_m))

    assert len(crops([held(0.001)], stage_two(0.08, closed=True, below_width_m=0.005))) == 1
    assert crops([held(0.03)], stage_two(0.08, closed=True, below_width_m=0.005)) == []
    assert len(crops([held(0.03)], stage_two(0.08, closed=True))) == 1
    # Pointing down (these grasps) it is a top-down grasp; the same approach turned to the side is not.
    side = Waypoint(position=approaches[0].action.position, quat_xyzw=(0.5, 0.5, 0.5, 0.5), gripper_open=True,
                    ignore_collision=False)  # the gripper's +Z along base +x, towards a cabinet
    sideways = dataclasses.replace(approaches[0], step=dataclasses.replace(approaches[0].step, action=side))
    assert len(crops(approaches[:1], stage_two(0.08, tilt_deg=30))) == 1
    assert crops([sideways], stage_two(0.08, tilt_deg=30)) == []
    assert len(crops([sideways], stage_two(0.08))) == 1


def test_a_replay_store_adds_its_corrections_to_training_only(store, tmp_path):
    from racer_real.errors import ConfigError
    from racer_real.training.data import load_split, training_steps
    from racer_real.training.pipeline import ActorData
    from racer_real.training.recipe import load_recipe

    from training_support import write_recipe

    recipe = load_recipe(write_recipe(tmp_path, "replay"))
    plain = ActorData.build(load_split(store, recipe), recipe.actor(), recipe, samples=False)
    split = load_split(store, recipe, replay_path=store)  # the store's recoveries once more, as a replay
    replayed = ActorData.build(split, recipe.actor(), recipe, samples=False)
    recoveries = [s for e in split.replay for s in e.steps if s.transition_type is TransitionType.RECOVERY]
    assert recoveries and len(split.replay) == 6 and split.summary()["replay_by_task"] == {"touch_cube": 3,
                                                                                          "grasp_cube": 3}
    assert len(replayed.train_steps) == len(plain.train_steps) + len(recoveries)
    assert [s.step.transition_type for s in replayed.train_steps[len(plain.train_steps):]] == \
        [TransitionType.RECOVERY] * len(recoveries)
    assert len(replayed.val_steps) == len(plain.val_steps)  # validation stays the store's own
    every = load_recipe(write_recipe(tmp_path, "replay_all", replay_transitions=["expert", "recovery"]))
    assert len(training_steps(split, every)) == len(training_steps(split, recipe)) + sum(
        s.action is not None and s.transition_type is TransitionType.EXPERT for e in split.replay for s in e.steps)
    with pytest.raises(ConfigError, match="transition 'perturbation' cannot be imitated"):
        load_recipe(write_recipe(tmp_path, "replay_bad", replay_transitions=["perturbation"]))


def test_store_repeats_repeat_the_stores_own_steps_not_the_replays(store, tmp_path):
    """Few real demos beside a large replayed sim store: each own step (stage one's samples, stage
    two's crops, and the epochs counted over them) comes up `store_repeats` times, the replay's once."""
    import dataclasses
    import math

    from racer_real.errors import ConfigError
    from racer_real.training.data import load_split, stage_two_samples, stage_two_steps
    from racer_real.training.pipeline import ActorData, _with_epochs
    from racer_real.training.recipe import load_recipe

    from training_support import write_recipe

    once = load_recipe(write_recipe(tmp_path, "own_once", actor_epochs=2.0, replay_transitions=["expert"]))
    thrice = load_recipe(write_recipe(tmp_path, "own_thrice", actor_epochs=2.0, replay_transitions=["expert"],
                                      store_repeats=3))
    split = load_split(store, once, replay_path=store)
    plain = ActorData.build(split, once.actor(), once, samples=False)
    repeated = ActorData.build(split, thrice.actor(), thrice)
    own = sum(not s.replayed for s in plain.train_steps)
    assert 0 < own < len(plain.train_steps) and plain.train_count == len(plain.train_steps)
    assert repeated.train_count == len(repeated.train) == plain.train_count + 2 * own
    unique = list({id(t): t for t in repeated.train}.values())  # one sample per step, in step order
    assert [sum(t is u for t in repeated.train) for u in unique] == [1 if s.replayed else 3
                                                                     for s in repeated.train_steps]

    one = once.actor()
    two = dataclasses.replace(one, stage_two=dataclasses.replace(one, bounds_lower=(-0.3,) * 3, bounds_upper=(0.3,) * 3,
                                                                 refine_open_approaches_m=0.08))
    refined = stage_two_steps(plain.train_steps, two.stage_two)
    own_refined = sum(not s.replayed for s in refined)
    assert 0 < own_refined < len(refined)
    crops = stage_two_samples(list(refined), two, two.stage_two, store_repeats=3)
    assert len(crops) == len(refined) + 2 * own_refined and len({id(c) for c in crops}) == len(refined)
    batch = two.stage_two.train.batch_size
    assert _with_epochs(two, thrice, repeated).stage_two.train.steps == math.ceil(2 * len(crops) / batch)
    with pytest.raises(ConfigError, match="store_repeats must be >= 1"):
        load_recipe(write_recipe(tmp_path, "own_none", store_repeats=0))


def test_actor_epochs_count_each_stages_own_samples(store, tmp_path):
    """Stage two trains on the approaches only: its epochs are passes over those, not over stage one's samples."""
    import dataclasses
    import math

    from racer_real.actor.data import is_approach
    from racer_real.training.data import load_split
    from racer_real.training.pipeline import ActorData, _with_epochs
    from racer_real.training.recipe import load_recipe

    from training_support import write_recipe

    recipe = load_recipe(write_recipe(tmp_path, "epochs", actor_epochs=4.0, far_target_repeats=3))
    one = recipe.actor()
    two = dataclasses.replace(one, stage_two=dataclasses.replace(one, bounds_lower=(-0.3,) * 3, bounds_upper=(0.3,) * 3,
                                                                 refine_open_approaches_m=0.08))
    data = ActorData.build(load_split(store, recipe), two, recipe, samples=False)
    approaches = sum(s.step.gripper_open and is_approach(s.action.position, s.step.X_BaseEE, 0.08)
                     for s in data.train_steps)
    assert 0 < approaches < len(data.train_steps) < data.train_count  # the far targets are repeated for stage one
    batch = one.train.batch_size
    config = _with_epochs(two, recipe, data)
    assert config.train.steps == math.ceil(4 * data.train_count / batch)
    assert config.stage_two.train.steps == math.ceil(4 * approaches / batch)
    assert _with_epochs(one, recipe, data).train.steps == config.train.steps  # a one-stage actor: stage one's alone


def test_rewordings_tell_a_steps_repeats_its_move_in_other_words(store, tmp_path):
    """The same weights told other words scored 61.2% and 52.5%: with `rewordings`, each repeat of
    a step after the first takes another template wording of the same move; one cloud behind all."""
    from racer_real.actor.language import format_language
    from racer_real.annotation.context import step_contexts
    from racer_real.annotation.template import annotate_template
    from racer_real.errors import ConfigError
    from racer_real.language.semantics import read_instruction
    from racer_real.training.data import load_split
    from racer_real.training.pipeline import ActorData
    from racer_real.training.recipe import load_recipe

    from training_support import write_recipe

    recipe = load_recipe(write_recipe(tmp_path, "reworded", store_repeats=3, rewordings=2,
                                      replay_transitions=["expert"]))
    split = load_split(store, recipe, replay_path=store)
    data = ActorData.build(split, recipe.actor(), recipe)
    told: dict[int, list[str]] = {}
    for sample in data.train:
        told.setdefault(id(sample.points), []).append(sample.language)
    assert len(told) == len(data.train_steps)
    for step, languages in zip(data.train_steps, told.values()):
        assert languages[0] == format_language(step.goal, step.instruction)
        assert len(languages) == (1 if step.replayed else 3) and len(set(languages)) == len(languages)
    assert [s.language for s in data.val] == [format_language(s.goal, s.instruction) for s in data.val_steps]
    # Other words, the same move: each rewording reads back as the template's own label of the step.
    episode = split.train[0]
    objects = episode.info.scene_objects
    labels = annotate_template(step_contexts(episode, objects), objects, seed=0, episode_key=episode.episode_id)
    names = [o.name for o in objects]
    own = [s for s in data.train_steps if not s.replayed and s.step in episode.steps]
    assert own
    for step in own:
        label = read_instruction(labels[episode.steps.index(step.step)].rich, names)
        for wording in step.wordings:
            reading = read_instruction(wording, names)
            assert (reading.directions, reading.gripper) == (label.directions, label.gripper), wording
    with pytest.raises(ConfigError, match="instruction_field must be one of"):
        load_recipe(write_recipe(tmp_path, "reworded_simple", rewordings=2, instruction_field="simple"))
