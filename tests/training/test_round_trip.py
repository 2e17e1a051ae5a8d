"""The CI round trip: `train` (a few steps) -> `finetune --from-sim` -> load the folder as a served
backend and answer a step; `--scratch` trains the same recipe from random weights."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from safetensors.torch import load_file

from racer_real import finetune as finetune_cmd
from racer_real import train as train_cmd
from racer_real.serving.backend import load_backend
from racer_real.serving.protocol import StepRequest
from racer_real.serving.racer_backend import RacerBackend
from racer_real.training.checkpoint import RacerCheckpoint

from training_support import CI_SUPERVISOR, episode, write_recipe


@pytest.fixture(scope="module")
def sim_checkpoint(store, tmp_path_factory):
    folder = tmp_path_factory.mktemp("recipes")
    out = tmp_path_factory.mktemp("runs") / "sim"
    code = train_cmd.main([str(store), "--out", str(out), "--recipe", str(write_recipe(folder, "pre")),
                           "--no-progress", "--json", str(out.parent / "train.json")])
    assert code == 0
    return out, folder


def test_train_writes_a_racer_checkpoint(sim_checkpoint):
    out, _ = sim_checkpoint
    result = json.loads((out.parent / "train.json").read_text())
    assert result["ok"] and result["finished"] and result["actor_step"] == 6
    assert result["data"]["validation_episodes"] >= 1 and result["data"]["actor_train_samples"] > 0
    card = RacerCheckpoint(out).check().card()
    assert card["mode"] == "pretrain" and card["provenance"]["git_commit"]
    assert [h["step"] for h in card["metrics"]["actor"]["validation_history"]] == [3, 6]
    assert "assessment_accuracy" in card["metrics"]["supervisor"]
    assert {"directions_agreement", "gripper_agreement", "objects_agreement"} <= set(card["metrics"]["supervisor"])
    assert (out / "model_card.md").read_text().startswith("# RACER checkpoint: pre")
    assert "kind: racer" in (out / "backend.yaml").read_text()


def test_finetune_from_sim_starts_from_the_sim_weights_and_serves(sim_checkpoint, store, tmp_path):
    sim, folder = sim_checkpoint
    recipe = write_recipe(folder, "ft", actor_epochs=1.0,
                          supervisor_overrides={**CI_SUPERVISOR,
                                                "lora": {"enabled": True, "r": 4, "alpha": 8}})
    out = tmp_path / "ft"
    sim = Path(shutil.copytree(sim, tmp_path / "sim"))  # the module's sim checkpoint stays as it was
    with open(sim / "backend.yaml", "a") as backend:
        backend.write("actor_augmentations: 3\n")  # how the sim one was served
    args = ["--from-sim", str(sim), str(store), "--out", str(out), "--recipe", str(recipe), "--no-progress"]
    assert finetune_cmd.main(args + ["--stop-after", "0"]) == 0  # only seeds step 0
    seeded, pretrained = load_file(out / "actor/model.safetensors"), load_file(sim / "actor/model.safetensors")
    assert seeded.keys() == pretrained.keys() and all((seeded[k] == pretrained[k]).all() for k in seeded)
    assert not (out / "backend.yaml").exists()  # unfinished runs are not servable

    assert finetune_cmd.main(args + ["--json", str(tmp_path / "ft.json")]) == 0
    result = json.loads((tmp_path / "ft.json").read_text())
    assert result["mode"] == "finetune_from_sim" and result["finished"] and result["actor_start_step"] == 0
    tuned = load_file(out / "actor/model.safetensors")
    assert any(not (tuned[k] == pretrained[k]).all() for k in tuned)
    assert RacerCheckpoint(out).card()["supervisor_config"]["pretrained_dir"].endswith("sim/supervisor")

    backend = load_backend(out)
    assert isinstance(backend, RacerBackend) and backend.supervisor is not None
    info = backend.handshake_info()
    assert info["model_ids"]["mode"] == "finetune_from_sim"
    obs = episode(0, "touch_cube").steps[0].observation
    request = StepRequest(request_id="r1", session="s", deadline_s=1e12, goal="grasp the red cube",
                          prev_instruction="", operator_instruction=None, observation=obs)
    reply = backend.step(request)
    assert reply.ask_for_help or np.all(np.isfinite(reply.waypoint.position))
    assert "supervisor_ms" in reply.timings_ms
    override = backend.step(StepRequest(request_id="r2", session="s", deadline_s=1e12, goal="grasp the red cube",
                                        prev_instruction=reply.instruction, operator_instruction="Move up a little.",
                                        observation=obs))
    assert override.instruction == "Move up a little." and override.waypoint is not None
    # An actor trained on the experts' half-turn labels is served with the least wrist turn, and
    # backend.yaml's actor and supervisor options reach them.
    assert backend.actor.least_turn and backend.supervisor.help_bias == 0
    (out / "backend.yaml").write_text((out / "backend.yaml").read_text().replace(
        "actor_least_turn: true", "actor_least_turn: false\nsupervisor_help_bias: 2.5"))
    served = load_backend(out)
    assert not served.actor.least_turn and served.supervisor.help_bias == 2.5
    assert served.actor.augmentations == 3  # carried over from the sim checkpoint's backend.yaml
    assert finetune_cmd.main(args) == 0  # finished: trains nothing, and keeps the edited settings
    again = load_backend(out)
    assert not again.actor.least_turn and again.supervisor.help_bias == 2.5 and again.actor.augmentations == 3


def test_scratch_trains_the_same_recipe_from_random_weights(sim_checkpoint, store, tmp_path):
    _, folder = sim_checkpoint
    recipe = write_recipe(folder, "scratch", supervisor_config="", instruction_field="none", actor_epochs=0.5)
    out = tmp_path / "scratch"
    assert finetune_cmd.main(["--scratch", str(store), "--out", str(out), "--recipe", str(recipe),
                              "--replay", str(store), "--no-progress"]) == 0
    card = RacerCheckpoint(out).card()
    assert card["mode"] == "finetune_scratch" and card["supervisor_config"] is None
    assert card["data"]["replay_store"] == str(store.resolve()) and sum(card["data"]["replay_by_task"].values()) == 6
    backend = load_backend(out)
    assert backend.supervisor is None
    obs = episode(1, "grasp_cube").steps[0].observation
    reply = backend.step(StepRequest(request_id="r", session="s", deadline_s=1e12, goal="grasp the blue cube",
                                     prev_instruction="", operator_instruction=None, observation=obs))
    assert reply.instruction == "grasp the blue cube" and reply.waypoint is not None


def test_bad_inputs_exit_non_zero_with_a_clear_error(store, tmp_path, capsys):
    assert finetune_cmd.main(["--from-sim", str(tmp_path / "missing"), str(store), "--out", str(tmp_path / "o")]) == 2
    assert "not a RACER checkpoint" in capsys.readouterr().err
    assert train_cmd.main([str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "not an episode store" in capsys.readouterr().err
