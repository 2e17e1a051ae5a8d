"""Held-out supervisor scores: the metric arithmetic on known replies, and the command on a trained checkpoint."""

import dataclasses
import json

import numpy as np
import pytest

from racer_real import train as train_cmd
from racer_real.language.prompt import Assessment, SupervisorOutput
from racer_real.supervisor.data import SupervisorSample
from racer_real.training import heldout
from racer_real.training.validate import reply_metrics

from training_support import write_recipe


def _sample(instruction, assessment=Assessment.SUCCESS, help_=False):
    return SupervisorSample(image=np.zeros((4, 4, 3), np.uint8), goal="open the drawer", prev_instruction="x",
                            state_description="", target="", next_instruction=instruction, assessment=assessment,
                            ask_for_help=help_, task="open_drawer")


def _reply(instruction, assessment=Assessment.SUCCESS, help_=False):
    return SupervisorOutput(assessment=assessment, analysis="", next_instruction=instruction, ask_for_help=help_,
                            well_formed=True)


def test_reply_metrics_count_agreement_help_and_false_alarms():
    samples = [_sample("Move left a little."), _sample("Move left a little."), _sample("Close the gripper."),
               _sample("Move down.", Assessment.FAILURE), _sample("", Assessment.FAILURE, help_=True),
               _sample("", Assessment.FAILURE, help_=True)]
    replies = [_reply("Move left slightly."), _reply("Move right a little."), _reply("Close the gripper.", help_=True),
               _reply("Move down.", Assessment.SUCCESS), _reply("Stop.", Assessment.FAILURE, help_=True),
               _reply("Move up.", Assessment.FAILURE)]
    m = reply_metrics(samples, replies)
    assert m["samples"] == 6 and m["catastrophic_samples"] == 2
    assert m["instruction_agreement"] == pytest.approx(3 / 4)  # only the "right" for "left" disagrees
    assert m["directions_agreement"] == pytest.approx(3 / 4) and m["gripper_agreement"] == 1.0
    assert m["assessment_accuracy"] == pytest.approx(5 / 6)
    assert m["ask_for_help_recall"] == 0.5 and m["false_help_rate"] == 0.25
    with pytest.raises(ValueError):
        reply_metrics(samples, replies[:-1])  # every sample needs its reply


def test_step_kinds_follow_the_prompt_and_the_target():
    first = dataclasses.replace(_sample("Move left."), prev_instruction=None)
    assert [heldout.step_kind(s) for s in (first, _sample("Move left."), _sample("Move up.", Assessment.FAILURE))] == [
        "first step", "after success", "after failure"]
    # A first step has no assessment to judge: no value, not "nan%".
    row = heldout.table({"first step": {"samples": 3, "assessment_accuracy": float("nan")}}).splitlines()[1]
    assert row.split()[2:] == ["3"] + ["-"] * 8


def test_image_donors_leave_no_sample_its_own():
    for seed in range(5):
        donors = heldout.image_donors(7, seed)
        assert all(j != i for i, j in enumerate(donors))
        assert sorted(donors) == list(range(7))  # every image used once
    assert list(heldout.image_donors(1, 0)) == [0]


def test_heldout_scores_the_checkpoints_own_validation_split(store, tmp_path):
    out = tmp_path / "run"
    assert train_cmd.main([str(store), "--out", str(out), "--recipe", str(write_recipe(tmp_path, "pre")),
                           "--no-progress"]) == 0
    assert heldout.main([str(out), str(store), "--threads", "1", "--no-progress", "--json",
                         str(tmp_path / "h.json")]) == 0
    result = json.loads((tmp_path / "h.json").read_text())
    card = json.loads((out / "model_card.json").read_text())
    overall = result["metrics"]["all"]
    assert result["episodes"] == card["data"]["validation_episodes"] >= 1
    assert result["split"] == "validation" and result["help_bias"] == 0
    assert len(result["replies"]) == result["metrics"]["all"]["samples"]
    assert {"target", "reply", "help_expected", "help_asked"} <= set(result["replies"][0])
    assert overall["samples"] == sum(m["samples"] for task, m in result["metrics"].items() if task != "all")
    assert 0 <= overall["instruction_agreement"] <= 1 and 0 <= overall["assessment_accuracy"] <= 1
    by_kind = result["metrics_by_step_kind"]
    assert set(by_kind) <= set(heldout.STEP_KINDS) and "first step" in by_kind
    assert sum(m["samples"] for m in by_kind.values()) == overall["samples"]
    assert by_kind["first step"]["samples"] == sum(r["step"] == 0 for r in result["replies"])
    # The whole store (as for a calibration store the supervisor never saw), readier to ask for help.
    assert heldout.main([str(out), str(store), "--threads", "1", "--no-progress", "--split", "all",
                         "--help-bias", "3", "--json", str(tmp_path / "all.json")]) == 0
    whole = json.loads((tmp_path / "all.json").read_text())
    assert whole["episodes"] == card["data"]["train_episodes"] + card["data"]["validation_episodes"]
    assert whole["metrics"]["all"]["samples"] > overall["samples"] and whole["help_bias"] == 3
    # Another sample's image beside each prompt: the same samples, scored and labelled as such.
    assert heldout.main([str(out), str(store), "--threads", "1", "--no-progress", "--images", "shuffled",
                         "--json", str(tmp_path / "shuffled.json")]) == 0
    shuffled = json.loads((tmp_path / "shuffled.json").read_text())
    assert shuffled["images"] == "shuffled" and result["images"] == "own"
    assert [r["target"] for r in shuffled["replies"]] == [r["target"] for r in result["replies"]]
    assert all(r["image_of"] == {"episode": r["episode"], "step": r["step"]} for r in result["replies"])
    assert all(r["image_of"] != {"episode": r["episode"], "step": r["step"]} for r in shuffled["replies"])
    assert heldout.main([str(out / "actor"), str(store), "--no-progress"]) != 0  # not a checkpoint folder
