"""Training data: task balancing and ask-for-help repeats reuse the rarer samples, never copy them."""

import pytest

from racer_real.training.data import balance_tasks, repeat_help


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


@pytest.mark.parametrize("balance", [False, True])
def test_actor_data_without_samples_counts_the_same_and_decodes_nothing(store, balance, tmp_path):
    from racer_real.training.data import load_split
    from racer_real.training.pipeline import ActorData
    from racer_real.training.recipe import load_recipe

    from training_support import write_recipe

    recipe = load_recipe(write_recipe(tmp_path, "count", balance_tasks=balance))
    full = ActorData.build(load_split(store, recipe), recipe.actor(), recipe)
    split = load_split(store, recipe)
    counted = ActorData.build(split, recipe.actor(), recipe, samples=False)  # the supervisor part's data
    assert counted.train_count == full.train_count == len(full.train) and not counted.train and not counted.val
    assert len(counted.val_steps) == len(full.val_steps)
    assert not any("arrays" in vars(step.images) for e in split.train + split.validation for step in e.steps)
    # building the samples leaves no decoded image behind either: the samples hold what they need
    assert not any("arrays" in vars(s.step.images) for s in full.train_steps)


def test_repeat_help_repeats_only_the_catastrophic_samples():
    class Sample:
        def __init__(self, ask_for_help):
            self.ask_for_help = ask_for_help

    samples = [Sample(False), Sample(True), Sample(False), Sample(True)]
    assert repeat_help(samples, 1) == samples
    repeated = repeat_help(samples, 3)
    assert len(repeated) == 8 and [sum(r is s for r in repeated) for s in samples] == [1, 3, 1, 3]
