"""`train --wrecks STORE`: another store's catastrophic steps join the vision tower's ruin stage (and the
language model's samples when the recipe's supervisor_wreck_repeats asks), and a store showing held-out
scenes is refused."""

import dataclasses
import json

import pytest

from racer_real import train as train_cmd
from racer_real.dataset.schema import TransitionType
from racer_real.dataset.store import EpisodeStore
from racer_real.errors import DatasetError
from racer_real.supervisor.train import VISION_FILE
from racer_real.training.data import Split, wreck_samples
from racer_real.training.recipe import load_recipe

from training_support import CI_SUPERVISOR, episode, write_recipe

RUIN_STAGE = {**CI_SUPERVISOR, "vision_pretrain": {"epochs": 1, "batch_size": 4, "targets": ["ruin"],
                                                   "validation_fraction": 0.0}}
TASKS = ("touch_cube", "grasp_cube")


def _wrecked(seed, recorded_seed=True):
    """An episode whose last scene is beyond recovery; a real recording has no scene seed."""
    e = episode(seed, TASKS[seed % 2])
    last = dataclasses.replace(e.steps[-1], transition_type=TransitionType.CATASTROPHIC)
    info = e.info if recorded_seed else dataclasses.replace(e.info, seed=None)
    return dataclasses.replace(e, info=info, steps=(*e.steps[:-1], last))


def _wreck_store(root, seeds, recorded_seed=True):
    store = EpisodeStore(root, create=True)
    for seed in seeds:
        store.write(_wrecked(seed, recorded_seed))
    return root


def _train(store, out, recipe, wrecks, capsys):
    code = train_cmd.main([str(store), "--out", str(out), "--recipe", str(recipe), "--part", "supervisor",
                           "--wrecks", str(wrecks), "--no-progress", "--json", str(out.parent / f"{out.name}.json")])
    return code, capsys.readouterr().err


def _trained_counts(store, tmp_path, capsys, name, **recipe_keys):
    wrecks = _wreck_store(tmp_path / f"{name}_wrecks", range(100, 104))
    recipe = write_recipe(tmp_path / "recipes", name, supervisor_overrides=RUIN_STAGE, **recipe_keys)
    code, err = _train(store, tmp_path / name, recipe, wrecks, capsys)
    assert code == 0, err
    card = json.loads((tmp_path / f"{name}.json").read_text())
    assert card["data"]["wreck_store"] == str(wrecks.resolve()) and card["data"]["supervisor_wreck_samples"] == 4
    vision = json.loads((tmp_path / name / "supervisor" / VISION_FILE).read_text())
    return card["data"]["supervisor_train_samples"], vision["vision_train_images"]


def test_wrecks_reach_the_vision_stage_and_the_language_model_where_asked(store, tmp_path, capsys):
    named, vision_images = _trained_counts(store, tmp_path, capsys, "ruin")
    # The training store holds no wreck: the stage's only ruined scenes are the four brought in, and by
    # default the language model sees none of them.
    assert vision_images == named + 4
    both, told_vision_images = _trained_counts(store, tmp_path, capsys, "ruin_told", supervisor_wreck_repeats=2)
    assert both == named + 2 * 4
    assert told_vision_images == named + 4  # the tower sees each wreck once, however often the language model does


def test_wrecks_of_held_out_scenes_without_a_ruin_stage_or_missing_are_refused(store, tmp_path, capsys):
    recipe = write_recipe(tmp_path / "recipes", "ruin", supervisor_overrides=RUIN_STAGE)
    leaking = _wreck_store(tmp_path / "leaking", range(6))  # the training store's own scenes, held-out ones too
    code, err = _train(store, tmp_path / "leak", recipe, leaking, capsys)
    assert code != 0 and "held-out" in err and "--seed" in err
    plain = write_recipe(tmp_path / "recipes", "plain")
    code, err = _train(store, tmp_path / "plain", plain, _wreck_store(tmp_path / "wrecks", [100]), capsys)
    assert code != 0 and "ruin" in err and not (tmp_path / "plain").exists()
    # A recipe that tells the language model the wrecks, with no --wrecks to tell.
    told = write_recipe(tmp_path / "recipes", "told_alone", supervisor_overrides=RUIN_STAGE, supervisor_wreck_repeats=1)
    code = train_cmd.main([str(store), "--out", str(tmp_path / "told_alone"), "--recipe", str(told), "--part",
                           "supervisor", "--no-progress"])
    assert code != 0 and "--wrecks" in capsys.readouterr().err and not (tmp_path / "told_alone").exists()


def test_recordings_without_a_scene_seed_are_not_taken_for_held_out_scenes(tmp_path):
    recipe = load_recipe(write_recipe(tmp_path / "recipes", "ruin", supervisor_overrides=RUIN_STAGE))
    held_out = Split(train=(), validation=(_wrecked(0, recorded_seed=False),))
    wrecks = _wreck_store(tmp_path / "real_wrecks", [1, 2], recorded_seed=False)
    found = wreck_samples(wrecks, held_out, recipe)
    assert len(found) == 2 and all(s.episode_id.startswith("real_wrecks:") for s in found)
    with pytest.raises(DatasetError, match="held-out"):
        wreck_samples(_wreck_store(tmp_path / "sim_wrecks", [0]), Split(train=(), validation=(_wrecked(0),)), recipe)
