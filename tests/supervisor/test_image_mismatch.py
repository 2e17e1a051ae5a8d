"""Modality dropout: a share of training samples is shown another sample's image of the same task."""

import dataclasses

import numpy as np
import pytest

from racer_real.errors import ConfigError
from racer_real.supervisor import SupervisorConfig, train_supervisor
from racer_real.supervisor.config import TinyLlavaConfig, TrainSettings
from racer_real.supervisor.data import samples_from_episodes
from racer_real.supervisor.train import _by_task, image_sources

SMALL = TinyLlavaConfig(image_size=64, patch_size=16, vision_hidden=64, vision_layers=1, text_hidden=128,
                        text_layers=2, text_intermediate=344, vocab_size=512, max_positions=512)


@pytest.fixture(scope="module")
def samples(episodes):
    found = list(samples_from_episodes(episodes, "rich", image_size=(64, 64)))
    # Two tasks, so that a swap can be seen to stay inside its own.
    return [dataclasses.replace(s, task="task_a" if i % 2 else "task_b") for i, s in enumerate(found)]


def test_no_mismatch_shows_every_sample_its_own_image(samples):
    assert all(a is s for a, s in zip(image_sources(samples, _by_task(samples), 0, 0, 0.0), samples))


def test_swaps_stay_in_the_task_come_at_the_asked_rate_and_replay(samples):
    same_task = _by_task(samples)
    swapped = shown = 0
    for step in range(200):
        donors = image_sources(samples, same_task, step, 0, 0.4)
        assert all(a is b for a, b in zip(donors, image_sources(samples, same_task, step, 0, 0.4)))  # replayable
        for s, donor in zip(samples, donors):
            assert donor.task == s.task
            swapped += donor is not s
            shown += 1
    assert 0.35 < swapped / shown < 0.45
    other_seed = image_sources(samples, same_task, 0, 1, 0.4)
    assert any(a is not b for a, b in zip(other_seed, image_sources(samples, same_task, 0, 0, 0.4)))


def test_repeated_samples_are_one_donor_and_never_their_own(samples):
    repeated = samples + [samples[0]] * 20  # as repeat_help makes them: references
    same_task = _by_task(repeated)
    assert sum(len(v) for v in same_task.values()) == len(samples)
    kept = sum(image_sources([samples[0]], same_task, step, 0, 0.95)[0] is samples[0] for step in range(100))
    assert kept <= 12  # 5 expected; counting the 21 references as donors kept it most of the time


def test_a_task_of_one_sample_keeps_its_image(samples):
    lonely = [dataclasses.replace(samples[0], task="alone")]
    assert image_sources(lonely, _by_task(lonely), 0, 0, 0.9)[0] is lonely[0]


def test_training_sees_the_swapped_images(samples, tmp_path):
    def losses(fraction, out):
        config = SupervisorConfig(tiny=SMALL, train=TrainSettings(batch_size=4, max_steps=3, lr=3e-3, warmup_steps=1,
                                                                  image_mismatch_fraction=fraction))
        return train_supervisor(config, samples, tmp_path / out, progress=False).losses

    own = losses(0.0, "own")
    assert losses(0.0, "own_again") == own  # the comparison below is not run-to-run noise
    assert not np.allclose(losses(0.9, "swapped"), own)


def test_fraction_out_of_range_is_refused():
    for bad in (-0.1, 1.0):
        with pytest.raises(ConfigError, match="image_mismatch_fraction"):
            TrainSettings(image_mismatch_fraction=bad)
