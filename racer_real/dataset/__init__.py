"""The episode store: typed episodes of keyframe steps on disk, crash-safe (docs/episode_store.md)."""

from racer_real.dataset.schema import (SCHEMA_VERSION, Domain, Episode, EpisodeInfo, ImageSource, Instructions,
                                       SceneObject, Step, TransitionType)
from racer_real.dataset.store import EpisodeStore, EpisodeWriter, validate_episode

__all__ = ["SCHEMA_VERSION", "Domain", "Episode", "EpisodeInfo", "EpisodeStore", "EpisodeWriter", "ImageSource",
           "Instructions", "SceneObject", "Step", "TransitionType", "validate_episode"]
