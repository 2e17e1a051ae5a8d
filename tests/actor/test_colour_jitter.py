import dataclasses
import math

import pytest
import torch

from actor_synth import scene_samples
from racer_real.actor.augment import grey_axis_rotation, jitter_colours
from racer_real.actor.config import TrainConfig
from racer_real.actor.data import collate
from racer_real.actor.inputs import ActorInputs
from racer_real.actor.train import augment_batch
from racer_real.errors import ConfigError


def _colours(seed: int = 0, batch: int = 4, points: int = 500) -> torch.Tensor:
    return torch.rand(batch, points, 3, generator=torch.Generator().manual_seed(seed))


def test_hue_turn_keeps_greys_and_brightness_and_turns_by_the_angle():
    R = grey_axis_rotation(torch.tensor([math.radians(120.0), math.radians(-30.0)]))
    grey = torch.tensor([0.4, 0.4, 0.4])
    assert torch.allclose(R @ grey, grey.expand(2, 3), atol=1e-6)
    red = torch.tensor([1.0, 0.0, 0.0])
    # A third of a turn about the grey axis takes red to green, exactly.
    assert torch.allclose(R[0] @ red, torch.tensor([0.0, 1.0, 0.0]), atol=1e-6)
    c = _colours()
    turned = torch.einsum("ij,bnj->bni", R[1], c)
    assert torch.allclose(turned.mean(-1), c.mean(-1), atol=1e-6)  # the mean channel (grey) is kept


def test_no_jitter_is_the_input_itself_and_off_by_default():
    t = TrainConfig()
    assert (t.colour_brightness, t.colour_saturation, t.colour_hue_deg, t.colour_channel_gain) == (0, 0, 0, 0)
    c, g = _colours(), torch.Generator().manual_seed(0)
    before = g.get_state()
    assert jitter_colours(c, 0, 0, 0, 0, g) is c
    assert torch.equal(g.get_state(), before)  # nothing drawn: the SE(3) stream of older recipes is unchanged


def test_each_sample_gets_its_own_draw_within_the_ranges_and_a_seed_replays_it():
    c = _colours(batch=64)
    jitter = (0.3, 0, 0, 0)  # brightness alone
    out = jitter_colours(c, *jitter, torch.Generator().manual_seed(5))
    assert not torch.equal(out, c) and out.shape == c.shape
    # Brightness alone: each sample's colours scaled by one factor in [0.7, 1.3] (clipped at 1).
    unclipped = (c * 1.3 < 1).all(-1)
    ratio = out[unclipped] / c[unclipped].clamp_min(1e-6)
    factors = torch.stack([(out[b] / c[b].clamp_min(1e-6))[unclipped[b]].median() for b in range(64)])
    assert ratio.min() >= 0.7 - 1e-4 and ratio.max() <= 1.3 + 1e-4
    assert factors.std() > 0.1  # not one factor for the whole batch
    assert torch.equal(out, jitter_colours(c, *jitter, torch.Generator().manual_seed(5)))
    assert not torch.equal(out, jitter_colours(c, *jitter, torch.Generator().manual_seed(6)))


def test_saturation_keeps_each_points_grey_and_everything_stays_in_range():
    c = 0.4 + 0.2 * _colours(batch=8)  # doubled saturation stays inside 0..1: no clipping moves the grey
    full = jitter_colours(c, 0.9, 0.9, 180, 0.9, torch.Generator().manual_seed(1))
    assert full.min() >= 0 and full.max() <= 1
    g = torch.Generator().manual_seed(2)
    # saturation 0.999: some samples lose almost all colour; their channels then sit near their grey.
    out = jitter_colours(c, 0, 0.999, 0, 0, g)
    spread = (out - out.mean(-1, keepdim=True)).abs().mean((1, 2)) / (c - c.mean(-1, keepdim=True)).abs().mean((1, 2))
    assert torch.allclose(out.mean(-1), c.mean(-1), atol=1e-5)  # saturation keeps each point's grey
    assert spread.min() < 0.5 and spread.max() > 1.2


def test_augment_batch_jitters_colours_only_when_asked_and_keeps_the_geometry(ci_config, minilm):
    batch = collate(scene_samples(8, seed=3), max_points=10_000)
    plain = ci_config
    inputs = ActorInputs(plain, minilm)
    jittered = dataclasses.replace(plain, train=dataclasses.replace(plain.train, colour_hue_deg=30.0,
                                                                    colour_brightness=0.2))
    a = augment_batch(batch, inputs, plain, torch.Generator().manual_seed(0))
    b = augment_batch(batch, inputs, jittered, torch.Generator().manual_seed(0))
    assert torch.equal(a.colors, batch.colors)
    assert not torch.equal(b.colors, batch.colors)
    # The colour draw comes after the SE(3) draw: the geometry is the same as without jitter.
    assert torch.equal(a.points, b.points) and torch.equal(a.target_position, b.target_position)


@pytest.mark.parametrize("key,value", [("colour_brightness", 1.0), ("colour_saturation", -0.1),
                                       ("colour_channel_gain", 1.5), ("colour_hue_deg", 200.0)])
def test_out_of_range_colour_jitter_is_a_config_error(key, value):
    with pytest.raises(ConfigError, match=key):
        TrainConfig(**{key: value})
