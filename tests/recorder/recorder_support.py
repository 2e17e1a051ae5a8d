"""Constants shared by the recorder tests (a module of its own: conftest names collide across folders)."""

TASK = "pick_and_place_fruit"
SEED = 1  # its first scene is one the expert solves, so no retry is spent
