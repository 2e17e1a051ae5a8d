"""`python -m racer_real.evaluation.first_approach`: a two-stage actor's first approach per goal object."""

import dataclasses
import json

import torch

from racer_real.actor import actor_preset
from racer_real.actor.checkpoint import save_checkpoint
from racer_real.actor.language import MiniLMEncoder
from racer_real.actor.model import MultiViewTransformer
from racer_real.evaluation import first_approach
from racer_real.training.checkpoint import RacerCheckpoint

SMALL = dict(image_size_px=32, patch_size_px=8, width=64, heads=4, per_view_layers=1, joint_layers=1,
             decoder_channels=8, max_points=2000)


def _untrained(root, two_stages: bool) -> RacerCheckpoint:
    config = dataclasses.replace(actor_preset("tiny"), name="ci", **SMALL)
    stage_two = dataclasses.replace(config, name="ci_two", voxel_m=0.005, bounds_lower=(-0.1, -0.1, -0.1),
                                    bounds_upper=(0.1, 0.1, 0.1)) if two_stages else None
    config = dataclasses.replace(config, stage_two=stage_two)
    torch.manual_seed(0)
    checkpoint = RacerCheckpoint(root)
    dim = MiniLMEncoder().dim
    save_checkpoint(checkpoint.actor_dir, MultiViewTransformer(config, dim), config, step=0)
    if stage_two is not None:
        save_checkpoint(checkpoint.actor_dir / "stage_two", MultiViewTransformer(stage_two, dim), stage_two, step=0)
    checkpoint.write_backend()
    return checkpoint


def test_both_stages_are_scored_per_goal_object(tmp_path, capsys):
    checkpoint = _untrained(tmp_path / "two", two_stages=True)
    out = tmp_path / "first.json"
    args = [str(checkpoint.root), "--task", "pick_and_place_fruit", "--domain", "sim", "--no-progress"]
    assert first_approach.main(args + ["--seed", "3", "--episodes", "3", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert [r["seed"] for r in result["seeds"]] == [3, 4, 5]
    assert {r["object"] for r in result["seeds"]} <= {"apple", "lemon", "banana"}
    for record in result["seeds"]:
        assert record["goal"].startswith(f"put the {record['object']} in")
        for stage in ("stage_one", "stage_two"):
            assert 0.0 < record[stage]["translation_m"] < 2.0 and 0.0 <= record[stage]["rotation_deg"] <= 180.0
    rows = result["objects"]
    assert sum(r["n"] for r in rows) == 3
    assert all(0 <= r[s]["reached"] <= r["n"] for r in rows for s in ("stage_one", "stage_two"))
    assert "| goal object | seeds |" in capsys.readouterr().out
    # Every seed reached once the tolerance takes in the whole cube: the count is the records'.
    assert first_approach.main(args + ["--seed", "3", "--episodes", "3", "--reach-tolerance", "10", "180",
                                       "--json", str(out)]) == 0
    assert all(r[s]["reached"] == r["n"] for r in json.loads(out.read_text())["objects"]
               for s in ("stage_one", "stage_two"))
    # Two wordings of each first instruction: how far the words alone move each stage's answer.
    assert first_approach.main(args + ["--seed", "3", "--episodes", "2", "--wordings", "2", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert all(r[s]["spread_m"] > 0 for r in result["seeds"] for s in ("stage_one", "stage_two"))
    assert all("median_spread_m" in r["stage_one"] for r in result["objects"])
    assert "cm moved by the wording" in capsys.readouterr().out


def test_bad_input_exits_2_with_the_reason(tmp_path, capsys):
    one_stage = _untrained(tmp_path / "one", two_stages=False)
    assert first_approach.main([str(one_stage.root), "--episodes", "1", "--no-progress"]) == 2
    assert "no two-stage actor" in capsys.readouterr().err
    assert first_approach.main([str(one_stage.root), "--episodes", "0"]) == 2
    assert "--episodes" in capsys.readouterr().err
    assert first_approach.main([str(one_stage.root), "--wordings", "0"]) == 2
    assert "--wordings" in capsys.readouterr().err
    assert first_approach.main([str(tmp_path / "missing"), "--episodes", "1"]) == 2
    assert "backend.yaml" in capsys.readouterr().err
