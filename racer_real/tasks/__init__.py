"""The task registry: the paper's four real-world tasks and the ones kept for unseen-task tests."""

from __future__ import annotations

from racer_real.errors import ConfigError, closest_names
from racer_real.tasks.base import GoalChange, SceneObject, Task, Variation

TRAIN_TASKS = ("open_drawer", "pick_and_place_fruit", "push_buttons", "put_item_on_shelf")
UNSEEN_TASKS = ("close_drawer", "stack_blocks")
ALL_TASKS = TRAIN_TASKS + UNSEEN_TASKS


def get_task(name: str) -> Task:
    """A fresh task object by name; unknown names raise ConfigError with the closest valid ones."""
    if name == "pick_and_place_fruit":
        from racer_real.tasks.pick_and_place_fruit import PickAndPlaceFruit

        return PickAndPlaceFruit()
    if name == "open_drawer":
        from racer_real.tasks.drawers import OpenDrawer

        return OpenDrawer()
    if name == "close_drawer":
        from racer_real.tasks.drawers import CloseDrawer

        return CloseDrawer()
    if name == "push_buttons":
        from racer_real.tasks.push_buttons import PushButtons

        return PushButtons()
    if name == "put_item_on_shelf":
        from racer_real.tasks.shelf import PutItemOnShelf

        return PutItemOnShelf()
    if name == "stack_blocks":
        from racer_real.tasks.stack_blocks import StackBlocks

        return StackBlocks()
    raise ConfigError(f"unknown task {name!r}; {closest_names(name, ALL_TASKS)}")


def resolve_tasks(name: str) -> tuple[str, ...]:
    """`all` -> the four training tasks, `unseen` -> the held-out ones, else the one name (checked)."""
    if name == "all":
        return TRAIN_TASKS
    if name == "unseen":
        return UNSEEN_TASKS
    get_task(name)
    return (name,)


__all__ = ["ALL_TASKS", "TRAIN_TASKS", "UNSEEN_TASKS", "GoalChange", "SceneObject", "Task", "Variation",
           "get_task", "resolve_tasks"]
