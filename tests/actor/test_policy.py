import numpy as np
import pytest
import torch

from actor_synth import CUBE_M, synthetic_observation
from racer_real.actor import ActorPolicy, format_language
from racer_real.actor.data import collate, sample_from_observation, samples_from_episodes
from racer_real.actor.model import MultiViewTransformer
from racer_real.contracts import Policy, Waypoint
from racer_real.dataset.schema import Episode, EpisodeInfo, Instructions, Step, TransitionType
from racer_real.errors import DatasetError


@pytest.fixture
def policy(ci_config, minilm):
    torch.manual_seed(0)
    return ActorPolicy(ci_config, MultiViewTransformer(ci_config, minilm.dim), minilm)


def test_predict_and_predict_batch_agree(policy):
    a, b = synthetic_observation((0.6, 0.1), (0.4, -0.2)), synthetic_observation((0.35, 0.25), (0.7, -0.1))
    wa = policy.predict(a, "touch the red cube", "move above the red cube")
    wb = policy.predict(b, "touch the blue cube", "go to the blue one")
    assert isinstance(wa, Waypoint) and isinstance(policy, Policy)
    assert policy.config.bounds.contains(wa.position, margin_m=0.25)
    batch = policy.predict_batch([a, b], ["touch the red cube", "touch the blue cube"],
                                 ["move above the red cube", "go to the blue one"])
    for single, batched in zip((wa, wb), batch):
        assert np.allclose(single.position, batched.position, atol=1e-3)
    # The logits behind them agree too: cloud padding and language padding are masked. (An untrained
    # model's rotation logits are nearly flat, so their argmax alone could flip on float noise.)
    samples = [sample_from_observation(o, g, "x", wa, policy.config.bounds, policy.config.voxel_m)
               for o, g in ((a, "red"), (b, "a much longer goal that pads the other text"))]
    with torch.no_grad():
        both = policy.model(**policy.inputs.model_inputs(collate(samples, 10_000, with_targets=False)))
        one = policy.model(**policy.inputs.model_inputs(collate(samples[:1], 10_000, with_targets=False)))
    for key in one:
        assert torch.allclose(one[key][0], both[key][0], atol=1e-4), key
    with pytest.raises(ValueError, match="as many goals"):
        policy.predict_batch([a], [], [])


def test_samples_from_episode_steps(ci_config):
    obs = synthetic_observation((0.6, 0.1), (0.4, -0.2))
    target = Waypoint(position=[0.6, 0.1, CUBE_M], quat_xyzw=[1, 0, 0, 0], gripper_open=False, ignore_collision=False)
    steps = [
        Step.from_observation(obs, target, instructions=Instructions(heuristic="move down", rich="reach the red cube")),
        Step.from_observation(obs, target, transition_type=TransitionType.PERTURBATION,
                              instructions=Instructions(heuristic="move left")),
        Step.from_observation(obs, target, transition_type=TransitionType.RECOVERY,
                              instructions=Instructions(heuristic="move back right")),
        Step.from_observation(obs, None),
    ]
    episode = Episode(info=EpisodeInfo(task="touch", goal="touch the red cube"), steps=steps)
    samples = samples_from_episodes([episode], ci_config.bounds, voxel_m=0.01)
    assert [s.language for s in samples] == [format_language("touch the red cube", "reach the red cube"),
                                             format_language("touch the red cube", "move back right")]
    red = samples[0].points[np.all(samples[0].colors > [0.8, -1, -1], axis=1) & (samples[0].colors[:, 1] < 0.2)]
    assert np.allclose(red.mean(0)[:2], [0.6, 0.1], atol=0.01)  # the cloud is in the base frame
    assert np.allclose(red[:, 2].mean(), CUBE_M, atol=0.005)
    bare = Episode(info=episode.info, steps=[Step.from_observation(obs, target)])
    with pytest.raises(DatasetError, match="annotate"):
        samples_from_episodes([bare], ci_config.bounds, voxel_m=0.01)
