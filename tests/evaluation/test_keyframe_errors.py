"""`python -m racer_real.evaluation.keyframes`: a checkpoint's open-loop error at every keyframe of a store."""

import dataclasses
import json

import torch

from racer_real import annotate, record_demo
from racer_real.actor import actor_preset
from racer_real.actor.checkpoint import save_checkpoint
from racer_real.actor.language import MiniLMEncoder
from racer_real.actor.model import MultiViewTransformer
from racer_real.dataset import EpisodeStore
from racer_real.evaluation import keyframes
from racer_real.training.checkpoint import RacerCheckpoint


def _untrained_checkpoint(root, instruction_field: str) -> RacerCheckpoint:
    config = dataclasses.replace(actor_preset("tiny"), name="ci", image_size_px=32, patch_size_px=8, width=64,
                                 heads=4, per_view_layers=1, joint_layers=1, decoder_channels=8, max_points=2000)
    torch.manual_seed(0)
    checkpoint = RacerCheckpoint(root)
    save_checkpoint(checkpoint.actor_dir, MultiViewTransformer(config, MiniLMEncoder().dim), config, step=0)
    checkpoint.write_backend()
    checkpoint.write_card({"recipe": {"instruction_field": instruction_field}})
    return checkpoint


def test_every_expert_keyframe_is_scored_per_task_and_index(tmp_path, capsys):
    store_dir = tmp_path / "demos"
    assert record_demo.main(["--sim", "--task", "open_drawer", "--demos", "2", "--perturbations", "0",
                             "--out", str(store_dir)]) == 0
    checkpoint = _untrained_checkpoint(tmp_path / "rich", "rich")
    args = [str(checkpoint.root), str(store_dir), "--no-progress"]
    assert keyframes.main(args) == 2  # trained on rich instructions: the demos must be annotated first
    assert "annotate" in capsys.readouterr().err
    assert annotate.main([str(store_dir)]) == 0
    capsys.readouterr()
    out_json = tmp_path / "keyframes.json"
    assert keyframes.main(args + ["--episodes", "1", "--json", str(out_json)]) == 0
    table = capsys.readouterr().out
    result = json.loads(out_json.read_text())
    episode = EpisodeStore(store_dir).load(result["steps"][0]["episode_id"])
    labelled = len(episode.steps) - 1  # every step but the last has the expert's next keyframe
    assert [r["keyframe"] for r in result["keyframes"]] == list(range(1, labelled + 1))
    assert sum(r["n"] for r in result["keyframes"]) == len(result["steps"]) == labelled  # one episode of two
    for step in result["steps"]:
        assert step["task"] == "open_drawer" and 0.0 < step["translation_m"] < 2.0  # untrained: off, inside the cube
        assert 0.0 <= step["rotation_deg"] <= 180.0
    assert f"| open_drawer | {labelled} | 1 |" in table
    assert keyframes.main(args + ["--task", "push_buttons"]) == 2  # no such episodes: says so
    assert "record demos" in capsys.readouterr().err
    assert keyframes.main(args + ["--episodes", "0"]) == 2
