"""The actor's training data: task balancing repeats the rarer tasks' samples, never copies them."""

import pytest

from racer_real.training.data import balance_tasks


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
