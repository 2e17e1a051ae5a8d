"""Domains of the twin: the clean "sim" domain and a shifted "real" one for sim-to-real experiments.

A policy pretrained on the sim domain meets, in the "real" domain, what a real station changes:

- appearance: every task object's colour is shifted in hue, saturation and brightness (a red
  apple stays reddish, so the language still holds), the table gets another colour and a
  procedural wood-grain texture;
- lighting: a warm key light from one side and a dimmer fill replace Drake's camera headlight,
  and the background is a grey wall instead of sky blue;
- the camera: its true pose is jittered per episode (a bumped tripod), and the pose the
  observations report (`Observation.X_BaseCamera`) differs from the true one by a fixed
  calibration error, so the point cloud is slightly mis-registered, as after a real calibration;
- D455 depth noise on.

`DomainConfig()` is the identity: a station built with it renders exactly as without a domain.
`apply_domain(...)` runs once while the station is built; the `AppliedDomain` it returns gives
each episode its true and reported camera poses.
"""

from __future__ import annotations

import colorsys
import dataclasses
import shutil
import tempfile
import weakref
from pathlib import Path

import numpy as np

from racer_real.errors import ConfigError, closest_names

@dataclasses.dataclass(frozen=True, kw_only=True)
class LightConfig:
    """One light of the VTK renderer (Drake's LightParameter), in the world (= base) frame."""

    type: str = "directional"  # "directional", "point" or "spot"
    rgb: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # metres; point and spot lights
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)  # directional and spot lights

    def __post_init__(self):
        if self.type not in ("directional", "point", "spot"):
            raise ConfigError(f"light type must be directional, point or spot, got {self.type!r}")
        if self.intensity < 0 or min(self.rgb) < 0 or max(self.rgb) > 1:
            raise ConfigError("light intensity must be >= 0 and rgb values in [0, 1]")


@dataclasses.dataclass(frozen=True, kw_only=True)
class DomainConfig:
    """How this domain differs from the clean sim. The defaults change nothing."""

    name: str = "sim"
    seed: int = 0  # draws the colour shifts, the texture and the calibration error (fixed per domain)
    hue_shift_deg: float = 0.0  # each object's hue moves by up to +/- this
    saturation_scale: tuple[float, float] = (1.0, 1.0)  # each object's saturation is scaled by U(lo, hi)
    value_scale: tuple[float, float] = (1.0, 1.0)  # and its brightness
    table_rgb: tuple[float, float, float] | None = None  # None keeps the scenario's table colour
    table_texture: bool = False  # procedural wood grain on the table (multiplies its colour)
    lights: tuple[LightConfig, ...] = ()  # () keeps Drake's default headlight
    background_rgb: tuple[float, float, float] | None = None  # None keeps Drake's default sky blue
    camera_jitter_m: float = 0.0  # true camera position moves by up to this per axis, per episode
    camera_jitter_deg: float = 0.0  # and its orientation by up to this about each axis
    calibration_error_m: float = 0.0  # reported minus true camera position (norm), fixed per domain
    calibration_error_deg: float = 0.0  # rotation between reported and true camera orientation
    depth_noise: bool | None = None  # True/False forces the D455 depth model on/off; None keeps the scenario's

    def __post_init__(self):
        for name in ("hue_shift_deg", "camera_jitter_m", "camera_jitter_deg", "calibration_error_m",
                     "calibration_error_deg"):
            if getattr(self, name) < 0:
                raise ConfigError(f"domain.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("saturation_scale", "value_scale"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ConfigError(f"domain.{name} must be (lo, hi) with 0 <= lo <= hi, got {(lo, hi)}")

    @property
    def is_identity(self) -> bool:
        return dataclasses.replace(self, name="sim", seed=0) == DomainConfig()

    @property
    def episode_label(self) -> str:
        """What an episode recorded here is labelled (EpisodeInfo.domain): "sim" unshifted, else "real"."""
        return "sim" if self.is_identity else "real"


PRESETS: dict[str, DomainConfig] = {
    "sim": DomainConfig(),
    # Sizes chosen to be what a careful real setup still gets wrong: colour casts of a camera's auto
    # white balance, 1-2 cm of tripod creep, and a calibration 5 mm / 0.6 degrees off (a good
    # ChArUco calibration reaches 1-3 mm; a hurried one, or one a few days old, this much).
    "real": DomainConfig(
        name="real", seed=1, hue_shift_deg=12.0, saturation_scale=(0.7, 0.95), value_scale=(0.75, 1.0),
        table_rgb=(0.78, 0.72, 0.62), table_texture=True,
        lights=(LightConfig(type="directional", rgb=(1.0, 0.9, 0.75), intensity=0.9, direction=(-0.5, -0.6, -0.62)),
                LightConfig(type="directional", rgb=(0.8, 0.85, 1.0), intensity=0.35, direction=(-0.3, 0.7, -0.65))),
        background_rgb=(0.42, 0.42, 0.40), camera_jitter_m=0.01, camera_jitter_deg=1.0,
        calibration_error_m=0.005, calibration_error_deg=0.6, depth_noise=True),
}
# The real domain in two halves, to tell which one a policy loses to: how the scene looks (colours,
# table, lights, background), and where the camera is and is said to be (jitter, calibration error).
# Same seed as "real": each half shifts exactly as the whole does.
_APPEARANCE = ("hue_shift_deg", "saturation_scale", "value_scale", "table_rgb", "table_texture", "lights",
               "background_rgb")
_GEOMETRY = ("camera_jitter_m", "camera_jitter_deg", "calibration_error_m", "calibration_error_deg")
PRESETS["real_appearance"] = dataclasses.replace(
    PRESETS["real"], name="real_appearance", **{k: getattr(DomainConfig(), k) for k in _GEOMETRY})
PRESETS["real_geometry"] = dataclasses.replace(
    PRESETS["real"], name="real_geometry", **{k: getattr(DomainConfig(), k) for k in _APPEARANCE})
DOMAIN_NAMES = tuple(PRESETS)


def domain_preset(name: str) -> DomainConfig:
    if name not in PRESETS:
        raise ConfigError(f"unknown domain {name!r}; {closest_names(name, list(PRESETS))}")
    return PRESETS[name]


def with_domain(scenario, domain: str | DomainConfig):
    """The scenario in `domain` (a preset name or a config); the D455 depth model follows the domain."""
    config = domain_preset(domain) if isinstance(domain, str) else domain
    camera = scenario.camera
    if config.depth_noise is not None:
        camera = dataclasses.replace(camera, d455=dataclasses.replace(camera.d455, noise=config.depth_noise))
    return dataclasses.replace(scenario, domain=config, camera=camera)


def _rotation(rng: np.random.Generator, max_deg: float) -> np.ndarray:
    from pydrake.math import RollPitchYaw

    return RollPitchYaw(np.radians(rng.uniform(-max_deg, max_deg, 3))).ToRotationMatrix().matrix()


def _fixed_offset(rng: np.random.Generator, norm_m: float, angle_deg: float) -> np.ndarray:
    """A transform whose translation has exactly `norm_m` and whose rotation exactly `angle_deg`."""
    from pydrake.common.eigen_geometry import AngleAxis

    X = np.eye(4)
    t, axis = rng.normal(size=3), rng.normal(size=3)
    X[:3, 3] = norm_m * t / np.linalg.norm(t)
    X[:3, :3] = AngleAxis(np.radians(angle_deg), axis / np.linalg.norm(axis)).rotation()
    return X


def shift_rgba(rgba: np.ndarray, hue_deg: float, saturation: float, value: float) -> np.ndarray:
    h, s, v = colorsys.rgb_to_hsv(*np.clip(rgba[:3], 0, 1))
    r, g, b = colorsys.hsv_to_rgb((h + hue_deg / 360.0) % 1.0, min(s * saturation, 1.0), min(v * value, 1.0))
    return np.array([r, g, b, rgba[3]])


def wood_texture(rng: np.random.Generator, size_px: int = 256) -> np.ndarray:
    """(size, size, 3) uint8 grey-scale wood grain: wavy stripes plus fine noise, mean ~0.85."""
    y, x = np.mgrid[0:size_px, 0:size_px] / size_px
    phase = rng.uniform(0, 2 * np.pi, 3)
    rings = np.sin(2 * np.pi * (14 * y + 0.6 * np.sin(2 * np.pi * (1.5 * x) + phase[0])
                                + 0.2 * np.sin(2 * np.pi * 5 * x + phase[1])) + phase[2])
    grain = 0.85 + 0.1 * rings + 0.04 * rng.normal(size=rings.shape)
    return (np.clip(grain, 0, 1)[..., None].repeat(3, axis=2) * 255).astype(np.uint8)


class AppliedDomain:
    """The domain as built into one station: per-episode camera poses and the texture files it uses."""

    def __init__(self, config: DomainConfig, texture_dir: Path | None = None):
        self.config = config
        self._X_TrueReported = _fixed_offset(np.random.default_rng([config.seed, 1]), config.calibration_error_m,
                                             config.calibration_error_deg)
        self.texture_dir = texture_dir
        if texture_dir is not None:  # Drake reads texture files by path; keep them while the station lives
            weakref.finalize(self, shutil.rmtree, str(texture_dir), True)

    @property
    def calibration_ref(self) -> str:
        return "sim:ground_truth" if self.config.calibration_error_m == self.config.calibration_error_deg == 0 \
            else f"sim:{self.config.name}_domain_calibration"

    def true_camera_pose(self, X_BaseCameraNominal: np.ndarray, episode_seed: int | None) -> np.ndarray:
        """The camera's actual pose this episode: the scenario's pose moved by the domain's jitter."""
        c = self.config
        if c.camera_jitter_m == 0 and c.camera_jitter_deg == 0:
            return np.array(X_BaseCameraNominal, dtype=float)
        rng = np.random.default_rng([c.seed, 2, 0 if episode_seed is None else int(episode_seed)])
        X_jitter = np.eye(4)
        X_jitter[:3, :3] = _rotation(rng, c.camera_jitter_deg)
        X_jitter[:3, 3] = rng.uniform(-c.camera_jitter_m, c.camera_jitter_m, 3)
        return np.asarray(X_BaseCameraNominal) @ X_jitter

    def reported_camera_pose(self, X_BaseCameraTrue: np.ndarray) -> np.ndarray:
        """What calibration says: the true pose off by the domain's fixed calibration error."""
        return np.asarray(X_BaseCameraTrue) @ self._X_TrueReported


def render_params(config: DomainConfig):
    from pydrake.all import LightParameter, RenderEngineVtkParams, Rgba

    params = RenderEngineVtkParams()
    if config.lights:
        params.lights = [LightParameter(type=light.type, color=Rgba(*light.rgb, 1.0), intensity=light.intensity,
                                        position=np.array(light.position), direction=np.array(light.direction),
                                        frame="world", cone_angle=45.0 if light.type == "spot" else 0.0)
                         for light in config.lights]
    if config.background_rgb is not None:
        params.default_clear_color = np.array(config.background_rgb)
    return params


def apply_domain(config: DomainConfig, plant, scene_graph, renderer_name: str, table_geometry: str) -> AppliedDomain:
    """Recolour and texture the perception geometry of `plant` (after Finalize) and add the renderer
    with the domain's lights. Robot links keep their look: only the world body's and the free task
    bodies' geometries change. `table_geometry` names the table's visual geometry."""
    from pydrake.all import BodyIndex, MakeRenderEngineVtk, PerceptionProperties, Rgba, Role

    if not scene_graph.HasRenderer(renderer_name):
        scene_graph.AddRenderer(renderer_name, MakeRenderEngineVtk(render_params(config)))
    if config.is_identity:
        return AppliedDomain(config)
    rng = np.random.default_rng([config.seed, 0])
    texture_dir = None
    if config.table_texture:
        import cv2

        texture_dir = Path(tempfile.mkdtemp(prefix="racer_domain_"))
        cv2.imwrite(str(texture_dir / "table.png"), wood_texture(rng))
    inspector = scene_graph.model_inspector()
    source = plant.get_source_id()
    robot = {plant.GetModelInstanceByName(n) for n in ("panda",) if plant.HasModelInstanceNamed(n)}
    shifts: dict[tuple, tuple[float, float, float]] = {}  # one shift per original colour: all "red" parts alike
    for i in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        if body.model_instance() in robot:
            continue
        for gid in inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body.index()), Role.kPerception):
            props = inspector.GetPerceptionProperties(gid)
            if props is None or not props.HasProperty("phong", "diffuse"):
                continue
            new = PerceptionProperties(props)
            rgba = props.GetProperty("phong", "diffuse")
            rgba = np.array([rgba.r(), rgba.g(), rgba.b(), rgba.a()])
            if inspector.GetName(gid).endswith(table_geometry):
                if config.table_rgb is not None:
                    rgba[:3] = config.table_rgb
                if texture_dir is not None:
                    new.UpdateProperty("phong", "diffuse_map", str(texture_dir / "table.png"))
            else:
                key = tuple(np.round(rgba, 3))
                if key not in shifts:
                    shifts[key] = (rng.uniform(-config.hue_shift_deg, config.hue_shift_deg),
                                   rng.uniform(*config.saturation_scale), rng.uniform(*config.value_scale))
                rgba = shift_rgba(rgba, *shifts[key])
            new.UpdateProperty("phong", "diffuse", Rgba(*rgba))
            # Drake cannot replace perception properties in place: remove the role, assign it anew.
            scene_graph.RemoveRole(source, gid, Role.kPerception)
            scene_graph.AssignRole(source, gid, new)
    return AppliedDomain(config, texture_dir)
