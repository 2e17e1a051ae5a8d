import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from actor_synth import scene_samples, synthetic_observation
from racer_real.actor import ActorPolicy, train_actor
from racer_real.actor.checkpoint import load_checkpoint, save_checkpoint
from racer_real.actor.data import collate
from racer_real.actor.inputs import ActorInputs
from racer_real.actor.losses import actor_loss
from racer_real.actor.model import MultiViewTransformer
from racer_real.errors import ConfigError


def _eval_loss(config, model, samples, encoder) -> float:
    inputs = ActorInputs(config, encoder)
    batch = collate(samples, config.max_points, torch.Generator().manual_seed(0))
    with torch.no_grad():
        loss, _ = actor_loss(model.eval()(**inputs.model_inputs(batch)), inputs.targets(batch))
    return float(loss)


@pytest.mark.parametrize("options", [{}, {"local_rotation_features": True, "language_film": True,
                                          "rotation_crop_px": 8}])
def test_training_lowers_the_loss_on_a_synthetic_task(ci_config, minilm, tmp_path, options):
    config = dataclasses.replace(ci_config, train=dataclasses.replace(ci_config.train, augment=False, steps=15),
                                 **options)
    samples = scene_samples(8, seed=0)
    torch.manual_seed(config.train.seed)  # train_actor initialises from this seed
    before = _eval_loss(config, MultiViewTransformer(config, minilm.dim), samples, minilm)
    result = train_actor(config, samples, tmp_path, language_encoder=minilm, progress=False)
    _, model, step = load_checkpoint(tmp_path)
    after = _eval_loss(config, model, samples, minilm)
    assert step == result.step == config.train.steps and result.samples_per_s > 0
    assert after < 0.75 * before, (before, after)
    assert np.mean(result.losses[-5:]) < np.mean(result.losses[:5])


def test_checkpoint_round_trips_exactly(ci_config, minilm, tmp_path):
    torch.manual_seed(1)
    model = MultiViewTransformer(ci_config, minilm.dim)
    save_checkpoint(tmp_path / "a", model, ci_config, step=7)
    config, loaded, step = load_checkpoint(tmp_path / "a")
    assert config == ci_config and step == 7
    for key, value in model.state_dict().items():
        assert torch.equal(loaded.state_dict()[key], value), key
    save_checkpoint(tmp_path / "b", loaded, config, step=7)
    obs = synthetic_observation((0.6, 0.1), (0.4, -0.2))
    args = (obs, "touch the red cube", "move above the red cube")
    direct = ActorPolicy(ci_config, model, minilm).predict(*args)
    reloaded = ActorPolicy.from_checkpoint(tmp_path / "b", language=minilm).predict(*args)
    assert np.array_equal(direct.to_array(), reloaded.to_array())
    with pytest.raises(ConfigError, match="model.safetensors is missing"):
        load_checkpoint(tmp_path)


def test_resume_continues_exactly_and_runs_are_deterministic(ci_config, minilm, tmp_path):
    config = dataclasses.replace(ci_config, train=dataclasses.replace(ci_config.train, steps=6, optimizer="lamb"))
    samples = scene_samples(10, seed=1)
    first = train_actor(config, samples, tmp_path / "split", language_encoder=minilm, stop_after=3, progress=False)
    assert first.step == 3
    second = train_actor(config, samples, tmp_path / "split", language_encoder=minilm, progress=False)
    assert second.start_step == 3 and second.step == 6
    whole = train_actor(config, samples, tmp_path / "whole", language_encoder=minilm, progress=False)
    assert whole.losses == first.losses + second.losses
    a, b = load_file(tmp_path / "split/model.safetensors"), load_file(tmp_path / "whole/model.safetensors")
    assert all(torch.equal(a[k], b[k]) for k in a)
    other = dataclasses.replace(config, width=32)
    with pytest.raises(ConfigError, match="another config"):
        train_actor(other, samples, tmp_path / "whole", language_encoder=minilm, progress=False)


@pytest.mark.slow  # ~45 s: two processes each load torch, transformers and MiniLM
def test_torchrun_ddp_trains_with_the_same_code(tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=os.pathsep.join([str(Path(__file__).parent),
                                                                          os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-port", "29517",
           str(Path(__file__).parent / "ddp_child.py"), str(tmp_path)]
    run = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    _, _, step = load_checkpoint(tmp_path)
    assert step == 2
    rank0, rank1 = load_file(tmp_path / "model.safetensors"), load_file(tmp_path / "rank1.safetensors")
    assert all(torch.equal(rank0[k], rank1[k]) for k in rank0)  # DDP kept both replicas identical
