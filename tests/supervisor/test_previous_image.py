"""`tiny.image_input`: the tower reads the front image, or also the step before's ("stacked"), or only the
change from it ("change"), or that change with a first step's own image ("scene_then_change")."""

import dataclasses

import numpy as np
import pytest
import torch

from racer_real.errors import ConfigError
from racer_real.supervisor import Supervisor, SupervisorConfig, train_supervisor
from racer_real.supervisor.config import TinyLlavaConfig, TrainSettings, VisionPretrainSettings
from racer_real.supervisor.data import _resize, corpus, samples_from_episode, samples_from_episodes
from racer_real.supervisor.encoding import encode_prompt
from racer_real.supervisor.model import build_tiny_llava
from racer_real.supervisor.tokenizer import train_tokenizer
from racer_real.supervisor.vision_pretrain import pretrain_vision_tower

CURRENT = TinyLlavaConfig(image_size=64, patch_size=16, vision_hidden=64, vision_layers=1, text_hidden=128,
                          text_layers=2, text_intermediate=344, vocab_size=512, max_positions=512)
INPUTS = {name: dataclasses.replace(CURRENT, image_input=name) for name in ("current", "stacked", "change",
                                                                            "scene_then_change")}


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


@pytest.mark.parametrize("image_input, channels", [("current", 3), ("stacked", 6), ("change", 3),
                                                    ("scene_then_change", 3)])
def test_the_tower_reads_the_frame_before_as_asked(samples, image_input, channels):
    s = next(x for x in samples if x.previous_image is not None)
    other = np.full_like(s.previous_image, 30)
    built = _built(INPUTS[image_input], samples)
    built.model.eval()
    reads = image_input != "current"
    assert built.image_input == image_input and built.reads_frame_before is reads

    def logits(previous):
        enc = encode_prompt(built.processor, s.image, s.prompt, previous_image=previous,
                            image_input=built.image_input)
        assert enc["pixel_values"].shape[1] == channels
        with torch.no_grad():
            return built.model(**enc).logits
    scene = image_input == "scene_then_change"
    # A first step: the image is its own before, or with "scene_then_change" shows itself (not a zero change).
    assert torch.equal(logits(None), logits(s.image)) is not scene
    assert torch.equal(logits(s.previous_image), logits(other)) is not reads
    if image_input in ("change", "scene_then_change"):
        assert not built.tower_pixels([s.image], [s.image]).any()  # nothing moved: nothing to see
    if scene:
        pixels = built.tower_pixels([s.image, s.image], [None, s.previous_image])
        assert torch.equal(pixels[0], built.tower_pixels([s.image])[0]) and pixels[0].any()
        assert torch.equal(pixels[1], built.tower_pixels([s.image], [s.previous_image])[0])


def test_the_change_tells_a_wreck_where_one_image_cannot(samples):
    """Each wreck shows exactly a named step's image; only the step before (dark) differs."""
    named = [s for s in samples if not s.ask_for_help]
    wrecks = [dataclasses.replace(w, image=named[i].image, previous_image=np.full_like(named[i].image, 20))
              for i, w in enumerate(s for s in samples if s.ask_for_help)]
    settings = VisionPretrainSettings(epochs=10, batch_size=4, lr=3e-3, validation_fraction=0.0, targets=("ruin",))
    final = {name: pretrain_vision_tower(_built(tiny, samples), named + wrecks, settings,
                                         progress=False).history[-1]["train_loss"] for name, tiny in INPUTS.items()}
    assert final["stacked"] < 0.3 * final["current"] and final["change"] < 0.3 * final["current"]


def test_trained_and_saved_with_the_change(samples, tmp_path):
    config = SupervisorConfig(tiny=INPUTS["change"], train=TrainSettings(batch_size=4, max_steps=3, lr=3e-3,
                                                                         warmup_steps=1, max_new_tokens=8),
                              vision_pretrain=VisionPretrainSettings(epochs=1, batch_size=4, targets=("ruin",),
                                                                     validation_fraction=0.0))
    train_supervisor(config, samples, tmp_path, progress=False)
    supervisor = Supervisor.from_pretrained(tmp_path)
    assert supervisor.model.image_input == "change"  # saved with the weights
    s = next(x for x in samples if x.previous_image is not None)
    assert supervisor.generate_reply(s.image, s.prompt, 8) == supervisor.generate_reply(s.image, s.prompt, 8,
                                                                                        s.image)


def test_an_unknown_image_input_is_refused():
    with pytest.raises(ConfigError, match="image_input"):
        TinyLlavaConfig(image_input="difference")
