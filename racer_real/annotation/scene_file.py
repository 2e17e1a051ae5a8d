"""The operator's scene file of a real episode: the objects on the table, for annotation.

There is no simulator ground truth on the real station, so whoever records writes (or edits)
`STORE/episode_NNNNNN/scene.yaml`:

    objects:
      - {name: apple, colour: red, shape: sphere, position: [0.45, 0.10, 0.03]}
      - {name: blue bowl, colour: blue, shape: container, position: [0.55, -0.22, 0.0]}

Positions are metres in the robot base frame (where the camera calibration puts them). The file
wins over the episode's stored `scene_objects`, so a correction needs no re-recording.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import yaml

from racer_real.config import load_dataclass
from racer_real.dataset import Episode, EpisodeStore, SceneObject
from racer_real.errors import ConfigError, DatasetError

SCENE_FILE = "scene.yaml"


@dataclasses.dataclass(frozen=True, kw_only=True)
class SceneFile:
    objects: tuple[SceneObject, ...] = ()

    def __post_init__(self):
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ConfigError(f"object names must be unique, got {names}")
        if any(not o.name.strip() for o in self.objects):
            raise ConfigError("every object needs a name")


def load_scene_objects(path: str | Path) -> tuple[SceneObject, ...]:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
        return load_dataclass(SceneFile, data, where=str(path)).objects
    except (yaml.YAMLError, ConfigError) as e:
        raise DatasetError(f"scene file {path} is invalid: {e}; see docs/augment_annotate.md for the format") from None


def scene_objects_of(store: EpisodeStore, episode: Episode) -> tuple[SceneObject, ...]:
    """The scene file's objects when the episode has one, else those stored with the episode."""
    path = store.root / episode.episode_id / SCENE_FILE
    return load_scene_objects(path) if path.is_file() else episode.info.scene_objects
