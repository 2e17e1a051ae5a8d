"""`augment --mistakes-from CKPT`: a policy's own wrong answers as mistakes (DAgger-style)."""

import dataclasses
import json

import numpy as np
import torch

from racer_real import augment
from racer_real.actor import actor_preset
from racer_real.actor.checkpoint import save_checkpoint
from racer_real.actor.language import MiniLMEncoder
from racer_real.actor.model import MultiViewTransformer
from racer_real.dataset import EpisodeStore, validate_episode
from racer_real.dataset.keyframes import CrucialKind
from racer_real.perturbation import PerturbationConfig, PerturbationSampler
from racer_real.training.checkpoint import RacerCheckpoint


def test_a_policy_answer_is_a_mistake_only_when_it_is_wrong(fruit_demo, rng):
    _, demo = fruit_demo
    sampler = PerturbationSampler(PerturbationConfig(), rng)
    keyframes = demo.keyframes()
    grasp = next(c for c in sampler.crucial_keyframes(keyframes) if c.kind is CrucialKind.GRASP)
    expert = keyframes[grasp.index]
    assert sampler.from_prediction(grasp, keyframes, expert) is None  # right: nothing to recover from
    x, y, z, w = expert.quat_xyzw
    turned = dataclasses.replace(expert, quat_xyzw=np.array([y, -x, w, -z]))  # the same grasp, half a turn round
    assert sampler.from_prediction(grasp, keyframes, turned) is None
    off = dataclasses.replace(expert, position=expert.position + np.array([0.03, 0.0, 0.0]))
    mistake = sampler.from_prediction(grasp, keyframes, off)
    assert mistake.mode == "policy" and np.allclose(mistake.mistake.position, off.position)
    assert mistake.two_step and np.allclose(mistake.recovery[-1].position, expert.position)  # back off, then grasp
    assert round(mistake.position_offset_m, 3) == 0.03
    early = dataclasses.replace(expert, gripper_open=not expert.gripper_open)
    assert sampler.from_prediction(grasp, keyframes, early) is not None  # the wrong gripper action is a miss
    outside = dataclasses.replace(expert, position=np.array([3.0, 0.0, 0.3]))
    assert sampler.from_prediction(grasp, keyframes, outside) is None  # the robot's checks would refuse it


def test_augment_rolls_out_a_checkpoints_own_misses(fruit_demo, tmp_path, capsys):
    source, _ = fruit_demo
    config = dataclasses.replace(actor_preset("tiny"), name="ci", image_size_px=32, patch_size_px=8, width=64,
                                 heads=4, per_view_layers=1, joint_layers=1, decoder_channels=8, max_points=2000)
    torch.manual_seed(0)
    checkpoint = RacerCheckpoint(tmp_path / "untrained")
    save_checkpoint(checkpoint.actor_dir, MultiViewTransformer(config, MiniLMEncoder().dim), config, step=0)
    checkpoint.write_backend()  # actor only, served as `serve` would
    checkpoint.write_card({"recipe": {"instruction_field": "rich"}})
    out_store, result_json = tmp_path / "aug", tmp_path / "aug.json"
    args = [str(source.root), "--out", str(out_store), "--candidates", "1", "--keep", "1", "--workers", "1",
            "--no-progress", "--json", str(result_json)]
    # Trained on rich instructions, it is not asked with none: the demos must be annotated first.
    assert augment.main(args + ["--mistakes-from", str(checkpoint.root)]) == 2
    assert "annotate" in capsys.readouterr().err and not out_store.exists()
    checkpoint.write_card({"recipe": {"instruction_field": "none"}})  # the RVT baseline's: the goal is its language
    assert augment.main(args + ["--mistakes-from", str(checkpoint.root)]) == 0
    [summary] = json.loads(result_json.read_text())["summaries"]
    assert summary["policy"]["asked"] == len(summary["keyframes"]) >= 2  # every crucial keyframe
    assert summary["policy"]["missed"] >= 1  # untrained weights miss
    assert "the policy missed" in capsys.readouterr().out
    store = EpisodeStore(out_store)
    policy_episodes = [e for e in store if e.info.meta["augmentation"]["mode"] == "policy"]
    assert len(policy_episodes) == summary["policy"]["kept"] + summary["policy"]["catastrophic"]
    for episode in policy_episodes:
        assert episode.info.meta["augmentation"]["key"].endswith(":policy")
        assert validate_episode(store, episode.episode_id) == []
    assert augment.main(args) == 2  # the same OUT without the checkpoint: other settings, refused
    assert augment.main(args + ["--mistakes-from", str(tmp_path / "nothing")]) == 2
    assert "no backend.yaml" in capsys.readouterr().err
    assert augment.main(args[:3] + ["--candidates", "0", "--keep", "0"]) == 2  # no samples, no policy: nothing
    assert "nothing to roll out" in capsys.readouterr().err
