"""A run stopped part-way continues from the step it stopped at, and ends where an uninterrupted run ends."""

import json
import shutil

import numpy as np
import pytest
from safetensors.torch import load_file

from racer_real.actor import ActorPolicy
from racer_real.errors import ConfigError
from racer_real.serving import load_backend
from racer_real.serving.protocol import StepRequest
from racer_real.training import finetune, load_recipe, pretrain
from racer_real.training.data import imitated_steps, load_split

from ci_sizes import ci_actor
from training_support import write_recipe


def test_resume_continues_from_the_step_it_stopped_at(store, tmp_path):
    recipe = load_recipe(write_recipe(tmp_path / "r", "actor_only", supervisor_config="", instruction_field="none"))
    first = pretrain(recipe, store, tmp_path / "split", stop_after=4, progress=False)
    assert (first.actor_start_step, first.actor_step, first.finished) == (0, 4, False)
    assert not (tmp_path / "split" / "backend.yaml").exists()
    second = pretrain(recipe, store, tmp_path / "split", progress=False)
    assert (second.actor_start_step, second.actor_step, second.finished) == (4, 6, True)
    history = json.loads((tmp_path / "split" / "actor" / "validation.json").read_text())
    assert [h["step"] for h in history] == [3, 4, 6]  # the history survives the resume

    whole = pretrain(recipe, store, tmp_path / "whole", progress=False)
    assert whole.actor_start_step == 0
    a, b = load_file(tmp_path / "split/actor/model.safetensors"), load_file(tmp_path / "whole/actor/model.safetensors")
    assert all((a[k] == b[k]).all() for k in a), "a resumed run must take the same steps as an uninterrupted one"
    trained = json.loads((tmp_path / "whole" / "model_card.json").read_text())
    again = pretrain(recipe, store, tmp_path / "whole", progress=False)  # finished: nothing left to do
    assert (again.actor_start_step, again.actor_step) == (6, 6)
    # ... and the card keeps the numbers of the run that trained (it used to say 0 steps, NaN loss).
    assert again.card["metrics"]["actor"] == trained["metrics"]["actor"]
    assert again.card["wall_time_s"]["actor"] == trained["wall_time_s"]["actor"]
    assert again.card["wall_time_s"]["data"] == trained["wall_time_s"]["data"]  # not the re-run's own load


def test_parts_train_separately_into_one_folder_servable_when_both_are_done(store, tmp_path):
    recipe = load_recipe(write_recipe(tmp_path / "r", "parts"))
    out = tmp_path / "parts"
    sup = pretrain(recipe, store, out, progress=False, part="supervisor")
    assert sup.actor_step == 0 and not sup.finished and not (out / "backend.yaml").exists()
    assert not (out / "actor" / "model.safetensors").exists()  # the supervisor part leaves the actor alone
    assert "assessment_accuracy" in sup.card["metrics"]["supervisor"]
    actor = pretrain(recipe, store, out, progress=False, part="actor")
    assert actor.finished and (out / "backend.yaml").is_file()
    card = json.loads((out / "model_card.json").read_text())
    assert {"actor", "supervisor"} <= set(card["metrics"]) and card["metrics"]["actor"]["validation_history"]
    assert "supervisor" in card["wall_time_s"] and "actor" in card["wall_time_s"]


def test_parts_at_once_the_last_to_finish_sees_the_other_and_makes_it_servable(store, tmp_path):
    """As documented, one part per core at the same time. The supervisor trains longer here, so the
    actor part ends while it still runs: at its own end the supervisor part must read the actor's
    progress and results afresh (it used to keep what it saw at its start: never servable)."""
    from concurrent.futures import ThreadPoolExecutor

    from ci_sizes import CI_SUPERVISOR

    slow = {**CI_SUPERVISOR, "train": {**CI_SUPERVISOR["train"], "epochs": 8}}
    recipe = load_recipe(write_recipe(tmp_path / "r", "at_once", supervisor_overrides=slow))
    out = tmp_path / "at_once"
    with ThreadPoolExecutor(2) as pool:
        sup = pool.submit(pretrain, recipe, store, out, progress=False, part="supervisor")
        actor = pool.submit(pretrain, recipe, store, out, progress=False, part="actor").result()
        sup = sup.result()
    assert not actor.finished, "precondition: the actor part ended first"
    assert sup.finished and (out / "backend.yaml").is_file()
    card = json.loads((out / "model_card.json").read_text())
    assert card["metrics"]["actor"]["validation_history"] and "assessment_accuracy" in card["metrics"]["supervisor"]
    assert {"actor", "supervisor"} <= set(card["wall_time_s"])


STAGE_TWO = {**ci_actor(steps=4), "name": "ci_stage_two", "voxel_m": 0.005,
             "bounds_lower": [-0.1, -0.1, -0.1], "bounds_upper": [0.1, 0.1, 0.1]}


def test_two_stage_actor_trains_stage_two_after_stage_one_and_resumes_inside_it(store, tmp_path):
    recipe = load_recipe(write_recipe(tmp_path / "r", "two_stage", supervisor_config="",
                                      actor_overrides={**ci_actor(steps=6), "stage_two": STAGE_TWO}))
    out = tmp_path / "two"
    first = pretrain(recipe, store, out, stop_after=8, progress=False)  # stage one's 6, stage two's first 2
    assert (first.actor_step, first.actor_total_steps, first.finished) == (8, 10, False)
    assert not (out / "backend.yaml").exists()
    second = pretrain(recipe, store, out, progress=False)
    assert (second.actor_start_step, second.actor_step, second.finished) == (8, 10, True)
    history = json.loads((out / "actor" / "validation.json").read_text())
    assert [(h["step"], h["stage"]) for h in history] == [(3, 1), (6, 1), (8, 2), (9, 2), (10, 2)]
    assert "loss" in history[0] and "loss" not in history[-1]  # stage two scores the whole actor
    assert second.card["metrics"]["actor"]["val_stage"] == 2

    policy = ActorPolicy.from_checkpoint(out / "actor")
    assert policy.stage_two is not None and policy.config.stage_two.name == "ci_stage_two"
    step = imitated_steps(load_split(store, recipe).validation, recipe)[0]
    assert recipe.actor().bounds.contains(policy.predict(step.observation, step.goal, step.instruction).position,
                                          margin_m=0.3)

    # Served with test-time augmentation (backend.yaml), both stages still answer; a bad count is refused.
    backend_yaml = out / "backend.yaml"
    backend_yaml.write_text(backend_yaml.read_text() + "actor_augmentations: 3\n")
    backend = load_backend(out)
    assert backend.actor.augmentations == 3 and backend.actor.stage_two is not None
    reply = backend.step(StepRequest(request_id="r", session="s", deadline_s=1e12, goal=step.goal, prev_instruction="",
                                     operator_instruction=step.instruction, observation=step.observation))
    assert reply.waypoint is not None and np.all(np.isfinite(reply.waypoint.position))
    backend_yaml.write_text(backend_yaml.read_text().replace("actor_augmentations: 3", "actor_augmentations: 0"))
    with pytest.raises(ConfigError, match="actor_augmentations"):
        load_backend(out)
    backend_yaml.write_text(backend_yaml.read_text().replace("actor_augmentations: 0", "actor_stage_two_answers: position\n"
                                                             "actor_stage_two_max_shift_m: 0.03"))
    backend = load_backend(out)
    assert (backend.actor.stage_two_answers, backend.actor.stage_two_max_shift_m) == ("position", 0.03)
    backend_yaml.write_text(backend_yaml.read_text() + "actor_stage_two_augmentations: 0\n")
    with pytest.raises(ConfigError, match="actor_stage_two_augmentations"):
        load_backend(out)
    backend_yaml.write_text(backend_yaml.read_text().replace("actor_stage_two_augmentations: 0",
                                                             "actor_stage_two_augmentations: 3"))
    assert load_backend(out).actor.stage_two_augmentations == 3
    backend_yaml.write_text(backend_yaml.read_text().replace("max_shift_m: 0.03", "max_shift_m: -0.03"))
    with pytest.raises(ConfigError, match="actor_stage_two_max_shift_m"):
        load_backend(out)
    backend_yaml.write_text(backend_yaml.read_text().replace("answers: position", "answers: heatmap"))
    with pytest.raises(ConfigError, match="actor_stage_two_answers"):
        load_backend(out)


def test_a_trained_one_stage_actor_becomes_the_stage_one_of_a_two_stage_recipe(store, tmp_path):
    one = load_recipe(write_recipe(tmp_path / "r1", "one", supervisor_config="", actor_overrides=ci_actor(steps=6)))
    two = load_recipe(write_recipe(tmp_path / "r2", "two", supervisor_config="",
                                   actor_overrides={**ci_actor(steps=6), "stage_two": STAGE_TWO}))
    out = tmp_path / "run"
    pretrain(one, store, out, progress=False)
    stage_one = load_file(out / "actor" / "model.safetensors")
    report = pretrain(two, store, out, progress=False)
    assert (report.actor_start_step, report.actor_step, report.finished) == (6, 10, True)  # stage two's 4 only
    assert all((stage_one[k] == v).all() for k, v in load_file(out / "actor" / "model.safetensors").items())
    assert ActorPolicy.from_checkpoint(out / "actor").stage_two is not None

    # Another stage two on the same stage one, once the old stage_two/ is removed: only it trains,
    # and the folder's config names it (a served folder's two configs must agree).
    shorter_two = {**STAGE_TWO, "train": {**STAGE_TWO["train"], "steps": 3}}
    retrained = load_recipe(write_recipe(tmp_path / "r4", "two_again", supervisor_config="",
                                         actor_overrides={**ci_actor(steps=6), "stage_two": shorter_two}))
    shutil.rmtree(out / "actor" / "stage_two")
    report = pretrain(retrained, store, out, progress=False)
    assert (report.actor_start_step, report.actor_step, report.finished) == (6, 9, True)
    assert all((stage_one[k] == v).all() for k, v in load_file(out / "actor" / "model.safetensors").items())
    assert ActorPolicy.from_checkpoint(out / "actor").config.stage_two.train.steps == 3

    other = load_recipe(write_recipe(tmp_path / "r3", "other", supervisor_config="",
                                     actor_overrides={**ci_actor(steps=7), "stage_two": STAGE_TWO}))
    pretrain(one, store, tmp_path / "run_one", progress=False)
    with pytest.raises(ConfigError, match="another config"):  # another stage one is not adopted
        pretrain(other, store, tmp_path / "run_one", progress=False)


def test_a_closed_move_refiner_trains_beside_a_trained_stage_two_and_fine_tunes_from_its_sim_weights(store, tmp_path):
    two = load_recipe(write_recipe(tmp_path / "r2", "two", supervisor_config="",
                                   actor_overrides={**ci_actor(steps=6), "stage_two": STAGE_TWO}))
    presses = {**STAGE_TWO, "name": "ci_presses", "train": {**STAGE_TWO["train"], "steps": 3},
               "refine_open_approaches_m": 0.01, "refine_closed_moves": True, "refine_closed_below_width_m": 0.005}
    three = load_recipe(write_recipe(tmp_path / "r3", "three", supervisor_config="", actor_overrides={
        **ci_actor(steps=6), "stage_two": STAGE_TWO, "stage_two_closed": presses}))
    out = tmp_path / "run"
    pretrain(two, store, out, progress=False)
    trained = {key: load_file(out / "actor" / key / "model.safetensors") for key in ("", "stage_two")}
    report = pretrain(three, store, out, progress=False)  # stage one's 6 and stage two's 4 kept, the new 3
    assert (report.actor_start_step, report.actor_step, report.finished) == (10, 13, True)
    for key, weights in trained.items():
        assert all((weights[k] == v).all() for k, v in load_file(out / "actor" / key / "model.safetensors").items())
    history = json.loads((out / "actor" / "validation.json").read_text())
    assert [h["stage"] for h in history if h["step"] > 10] == [3, 3]  # scored as served: with both refiners
    policy = ActorPolicy.from_checkpoint(out / "actor")
    assert list(policy.refiners) == ["stage_two", "stage_two_closed"]
    assert policy.config.stage_two_closed.name == "ci_presses"

    # Fine-tuned from it, each stage starts from its own sim weights (step 0 of each: the sim's).
    tuned = tmp_path / "tuned"
    finetune(three, store, tuned, from_sim=out, stop_after=0, progress=False)
    sim_closed = load_file(out / "actor" / "stage_two_closed" / "model.safetensors")
    seeded = load_file(tuned / "actor" / "stage_two_closed" / "model.safetensors")
    assert all((sim_closed[k] == v).all() for k, v in seeded.items())
    assert finetune(three, store, tuned, from_sim=out, progress=False).actor_step == 13
