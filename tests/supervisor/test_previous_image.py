"""`tiny.previous_image`: the tower reads the step before's front image stacked on the current one."""

import dataclasses

import numpy as np
import pytest
import torch

from racer_real.supervisor import Supervisor, SupervisorConfig, train_supervisor
from racer_real.supervisor.config import TinyLlavaConfig, TrainSettings, VisionPretrainSettings
from racer_real.supervisor.data import _resize, corpus, samples_from_episode, samples_from_episodes
from racer_real.supervisor.encoding import encode_prompt
from racer_real.supervisor.model import build_tiny_llava
from racer_real.supervisor.tokenizer import train_tokenizer
from racer_real.supervisor.vision_pretrain import pretrain_vision_tower

ONE = TinyLlavaConfig(image_size=64, patch_size=16, vision_hidden=64, vision_layers=1, text_hidden=128,
                      text_layers=2, text_intermediate=344, vocab_size=512, max_positions=512)
STACKED = dataclasses.replace(ONE, previous_image=True)


@pytest.fixture(scope="module")
def samples(episodes):
    return list(samples_from_episodes(episodes, "rich", image_size=(64, 64)))


def _built(tiny, samples):
    torch.manual_seed(0)
    return build_tiny_llava(tiny, train_tokenizer(corpus(samples), vocab_size=tiny.vocab_size))


def test_each_sample_carries_the_step_befores_image(episodes):
    for episode in episodes:
        for s in samples_from_episode(episode, "rich", (64, 64)):
            if s.step_index == 0:
                assert s.previous_image is None
            else:
                assert np.array_equal(s.previous_image, _resize(episode.steps[s.step_index - 1].rgb, (64, 64)))
    wrecks = list(samples_from_episodes(episodes, "rich", (64, 64), catastrophic_only=True))
    assert wrecks and all(s.previous_image is not None and s.previous_image.shape == (64, 64, 3) for s in wrecks)


def test_a_stacking_tower_reads_the_previous_image_and_a_one_image_tower_does_not(samples):
    s = next(x for x in samples if x.previous_image is not None)
    other = np.full_like(s.previous_image, 30)
    for tiny, stacks in ((STACKED, True), (ONE, False)):
        built = _built(tiny, samples)
        assert built.stacks_previous_image is stacks
        built.model.eval()

        def logits(previous):
            enc = encode_prompt(built.processor, s.image, s.prompt, previous_image=built.previous_input(s.image,
                                                                                                       previous))
            assert enc["pixel_values"].shape[1] == (6 if stacks else 3)
            with torch.no_grad():
                return built.model(**enc).logits
        assert torch.equal(logits(None), logits(s.image))  # a first step: the current image twice
        assert torch.equal(logits(s.previous_image), logits(other)) is not stacks


def test_the_change_tells_a_wreck_where_one_image_cannot(samples):
    """Each wreck shows exactly a named step's image; only the step before (dark) differs."""
    named = [s for s in samples if not s.ask_for_help]
    wrecks = [dataclasses.replace(w, image=named[i].image, previous_image=np.full_like(named[i].image, 20))
              for i, w in enumerate(s for s in samples if s.ask_for_help)]
    settings = VisionPretrainSettings(epochs=10, batch_size=4, lr=3e-3, validation_fraction=0.0, targets=("ruin",))
    final = {}
    for tiny in (ONE, STACKED):
        final[tiny.previous_image] = pretrain_vision_tower(_built(tiny, samples), named + wrecks, settings,
                                                           progress=False).history[-1]["train_loss"]
    assert final[True] < 0.3 * final[False]


def test_trained_and_saved_with_the_previous_frame(samples, tmp_path):
    config = SupervisorConfig(tiny=STACKED, train=TrainSettings(batch_size=4, max_steps=30, lr=3e-3, warmup_steps=1,
                                                                max_new_tokens=8),
                              vision_pretrain=VisionPretrainSettings(epochs=1, batch_size=4, targets=("ruin",),
                                                                     validation_fraction=0.0))
    train_supervisor(config, samples, tmp_path, progress=False)
    supervisor = Supervisor.from_pretrained(tmp_path)
    assert supervisor.model.stacks_previous_image
    s = next(x for x in samples if x.previous_image is not None)
    assert supervisor.generate_reply(s.image, s.prompt, 8) == supervisor.generate_reply(s.image, s.prompt, 8,
                                                                                        s.image)
