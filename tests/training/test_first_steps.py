"""`train --first-steps STORE`: another store's first steps join the supervisor's training samples (more
scenes per goal), with its vision stage on first_directions; a store showing held-out scenes is refused."""

import json

import pytest

from racer_real import train as train_cmd
from racer_real.dataset.store import EpisodeStore
from racer_real.errors import DatasetError
from racer_real.supervisor.train import VISION_FILE
from racer_real.training.data import Split, first_step_samples, load_split, supervisor_samples
from racer_real.training.recipe import load_recipe

from training_support import CI_SUPERVISOR, episode, write_recipe

FIRST_LOOK = {**CI_SUPERVISOR, "tiny": {**CI_SUPERVISOR["tiny"], "image_input": "scene_then_change"},
              "vision_pretrain": {"epochs": 1, "batch_size": 4, "targets": ["first_directions"],
                                  "validation_fraction": 0.0}}
TASKS = ("touch_cube", "grasp_cube")


def _scenes(root, seeds):
    store = EpisodeStore(root, create=True)
    for seed in seeds:
        store.write(episode(seed, TASKS[seed % 2]))
    return root


def _train(store, out, recipe, first_steps, capsys):
    code = train_cmd.main([str(store), "--out", str(out), "--recipe", str(recipe), "--part", "supervisor",
                           "--first-steps", str(first_steps), "--no-progress",
                           "--json", str(out.parent / f"{out.name}.json")])
    return code, capsys.readouterr().err


def test_first_steps_join_the_language_model_and_the_vision_stage(store, tmp_path, capsys):
    scenes = _scenes(tmp_path / "scenes", range(100, 105))
    recipe = write_recipe(tmp_path / "recipes", "first_look", supervisor_overrides=FIRST_LOOK)
    code, err = _train(store, tmp_path / "run", recipe, scenes, capsys)
    assert code == 0, err
    card = json.loads((tmp_path / "run.json").read_text())
    data = card["data"]
    assert data["first_step_store"] == str(scenes.resolve()) and data["supervisor_first_step_samples"] == 5
    own = supervisor_samples(load_split(store, load_recipe(recipe)).train, load_recipe(recipe))
    assert data["supervisor_train_samples"] == len(own) + 5  # the language model learns them too
    vision = json.loads((tmp_path / "run" / "supervisor" / VISION_FILE).read_text())
    assert vision["vision_train_images"] == data["supervisor_train_samples"]  # no wreck: one image each


def test_first_steps_of_held_out_scenes_are_refused(store, tmp_path, capsys):
    recipe = write_recipe(tmp_path / "recipes", "first_look", supervisor_overrides=FIRST_LOOK)
    code, err = _train(store, tmp_path / "leak", recipe, _scenes(tmp_path / "leaking", range(6)), capsys)
    assert code != 0 and "held-out" in err and "--first-steps" in err and "--seed" in err
    found = first_step_samples(_scenes(tmp_path / "other", [7, 8]), Split(train=(), validation=(episode(0, TASKS[0]),)),
                               load_recipe(recipe))
    assert [s.step_index for s in found] == [0, 0] and all(s.episode_id.startswith("other:") for s in found)
    with pytest.raises(DatasetError, match="held-out"):
        first_step_samples(_scenes(tmp_path / "same", [0]), Split(train=(), validation=(episode(0, TASKS[0]),)),
                           load_recipe(recipe))
