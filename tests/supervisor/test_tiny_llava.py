"""The default supervisor: a tiny LlavaForConditionalGeneration trained from scratch on this CPU."""

import dataclasses
import logging
from pathlib import Path

import numpy as np
from PIL import Image
import pytest
import torch

from racer_real.errors import ConfigError
from racer_real.language.prompt import SupervisorOutput
from racer_real.supervisor import Supervisor, SupervisorConfig, load_supervisor_config, train_supervisor
from racer_real.supervisor.config import TinyLlavaConfig, TrainSettings
from racer_real.supervisor.data import corpus, samples_from_episodes
from racer_real.supervisor.encoding import collate, encode_example
from racer_real.supervisor.model import build_tiny_llava, count_parameters
from racer_real.supervisor.tokenizer import train_tokenizer
from racer_real.supervisor.train import latest_checkpoint

REPO = Path(__file__).resolve().parents[2]
# Same classes and code path as the default, at a size that trains in seconds on a shared CPU.
SMALL = TinyLlavaConfig(image_size=64, patch_size=16, vision_hidden=64, vision_layers=1, text_hidden=128,
                        text_layers=2, text_intermediate=344, vocab_size=512, max_positions=512)


@pytest.fixture(scope="module")
def samples(episodes):
    return list(samples_from_episodes(episodes, "rich", image_size=(64, 64)))


def test_trains_saves_loads_and_resumes(samples, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="racer_real.supervisor.train")
    config = SupervisorConfig(tiny=SMALL, train=TrainSettings(batch_size=4, max_steps=8, lr=3e-3, warmup_steps=2,
                                                              checkpoint_every=4, max_new_tokens=12))
    result = train_supervisor(config, samples, tmp_path, progress=False)
    assert result.steps == 8 and len(result.losses) == 8
    assert np.mean(result.losses[-2:]) < 0.8 * np.mean(result.losses[:2])  # loss drops from scratch
    assert latest_checkpoint(tmp_path).name == "checkpoint-000008"
    # Without a bar (a background run) each checkpoint says where training is.
    assert any("supervisor step 4 of 8: loss" in r.getMessage() for r in caplog.records)

    supervisor = Supervisor.from_pretrained(tmp_path)
    s = samples[1]
    out = supervisor.next_instruction(s.image, s.goal, s.prev_instruction, s.state_description)
    assert isinstance(out, SupervisorOutput)
    again = Supervisor.from_pretrained(tmp_path).generate_reply(s.image, s.prompt, 12)
    assert again == out.raw  # save/load round-trips the weights exactly (greedy decoding)

    # Resume: a longer run picks up at step 8 from the checkpoint instead of starting over.
    longer = dataclasses.replace(config, train=dataclasses.replace(config.train, max_steps=10))
    resumed = train_supervisor(longer, samples, tmp_path, progress=False)
    assert resumed.resumed_from_step == 8 and len(resumed.losses) == 2


def test_default_size_model_steps_and_generates(samples):
    """The default size (CLIP 128 x 2, Llama 256 x 4) builds from configs, takes a step and generates."""
    tok = train_tokenizer(corpus(samples), vocab_size=1024)
    torch.manual_seed(0)
    built = build_tiny_llava(TinyLlavaConfig(), tok)
    assert 3.0e6 < count_parameters(built.model) < 4.5e6
    s = samples[1]
    batch = collate([encode_example(built.processor, s.image, s.prompt, s.target)], tok.pad_token_id)
    assert int((batch["input_ids"] == tok.convert_tokens_to_ids("<image>")).sum()) == 196  # 14 x 14 patches
    loss = built.model(**batch).loss
    loss.backward()
    assert torch.isfinite(loss) and built.model.lm_head.weight.grad is not None
    enc = {k: v for k, v in batch.items() if k != "labels"}
    out = built.model.generate(**enc, max_new_tokens=4, min_new_tokens=4, do_sample=False)
    assert out.shape[1] == batch["input_ids"].shape[1] + 4


@pytest.mark.slow
def test_default_size_loss_drops(samples, tmp_path):
    config = load_supervisor_config(REPO / "training" / "supervisor_tiny.yaml",
                                    overrides={"train": {"max_steps": 30, "batch_size": 4, "warmup_steps": 5}})
    full = list(samples_from_episodes_224(samples))
    result = train_supervisor(config, full, tmp_path, progress=False)
    assert np.mean(result.losses[-3:]) < 0.5 * np.mean(result.losses[:3])


def samples_from_episodes_224(samples):
    for s in samples:
        yield dataclasses.replace(s, image=np.asarray(Image.fromarray(s.image).resize((224, 224))))


def test_shipped_configs_load():
    tiny = load_supervisor_config(REPO / "training" / "supervisor_tiny.yaml")
    assert tiny.architecture == "tiny_llava" and not tiny.lora.enabled
    paper = load_supervisor_config(REPO / "training" / "supervisor_paper.yaml",
                                   overrides={"pretrained_dir": "/models/llama3-llava-next-8b"})
    assert paper.architecture == "llava_next" and paper.lora.enabled
    assert (paper.lora.r, paper.lora.alpha, paper.train.lr) == (128, 256, 2e-5)


def test_config_errors_say_what_to_do():
    with pytest.raises(ConfigError, match="pretrained_dir"):
        SupervisorConfig(architecture="llava_next")
    with pytest.raises(ConfigError, match="did you mean"):
        SupervisorConfig(architecture="tiny_lava")
    with pytest.raises(ConfigError, match="no training samples"):
        train_supervisor(SupervisorConfig(), [], "/tmp/unused")
