"""The RVT-style actor: point cloud + proprioception + language -> next 6-DoF waypoint.

    from racer_real.actor import ActorPolicy, actor_preset, train_actor
    result = train_actor(actor_preset("tiny"), samples, "runs/actor")
    policy = ActorPolicy.from_checkpoint("runs/actor")
    waypoint = policy.predict(observation, goal, instruction)
"""

from racer_real.actor.config import ActorConfig, TrainConfig, actor_preset, load_actor_config
from racer_real.actor.data import ActorDataset, ActorSample, sample_from_observation
from racer_real.actor.language import LanguageEncoder, MiniLMEncoder, T5Encoder, format_language
from racer_real.actor.policy import ActorPolicy
from racer_real.actor.train import TrainResult, train_actor

__all__ = ["ActorConfig", "TrainConfig", "actor_preset", "load_actor_config", "ActorDataset", "ActorSample",
           "sample_from_observation", "LanguageEncoder", "MiniLMEncoder", "T5Encoder", "format_language",
           "ActorPolicy", "TrainResult", "train_actor"]
