from pathlib import Path

import pytest

from racer_real.actor.config import PRESETS, actor_preset, load_actor_config
from racer_real.errors import ConfigError

TRAINING = Path(__file__).resolve().parents[2] / "training"


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_shipped_yaml_matches_its_preset(name):
    assert load_actor_config(TRAINING / f"actor_{name}.yaml") == PRESETS[name]


def test_paper_preset_has_rvt_sizes():
    c = actor_preset("paper")
    assert (len(c.views), c.image_size_px, c.patch_size_px, c.width, c.per_view_layers + c.joint_layers,
            c.heads, c.rotation_bins) == (5, 220, 11, 512, 8, 8, 72)
    assert c.train.optimizer == "lamb" and c.train.lr == 1.5e-3


def test_bad_configs_name_what_is_wrong(tmp_path):
    with pytest.raises(ConfigError, match="did you mean 'tiny'"):
        actor_preset("tinny")
    bad = tmp_path / "a.yaml"
    bad.write_text("name: x\nimage_sise_px: 64\n")
    with pytest.raises(ConfigError, match="image_sise_px.*image_size_px"):
        load_actor_config(bad)
    bad.write_text("views: [top, fornt]\n")
    with pytest.raises(ConfigError, match="fornt.*front"):
        load_actor_config(bad)
    bad.write_text("image_size_px: 60\npatch_size_px: 8\n")
    with pytest.raises(ConfigError, match="multiple"):
        load_actor_config(bad)


def test_stage_two_loads_from_yaml_and_says_what_is_wrong(tmp_path):
    path = tmp_path / "two.yaml"
    path.write_text("stage_two:\n  bounds_lower: [-0.1, -0.1, -0.1]\n  bounds_upper: [0.1, 0.1, 0.1]\n"
                    "  train: {steps: 30}\ntrain: {steps: 50}\n")
    config = load_actor_config(path)
    assert config.stage_two.bounds.size.tolist() == pytest.approx([0.2] * 3)
    assert config.total_steps == 80 and actor_preset("tiny").total_steps == actor_preset("tiny").train.steps
    path.write_text("stage_two:\n  image_sise_px: 64\n")  # the nested key is named, not swallowed
    with pytest.raises(ConfigError, match="stage_two.*image_sise_px"):
        load_actor_config(path)
    path.write_text("stage_two:\n  bounds_lower: [0.1, -0.1, -0.1]\n  bounds_upper: [0.3, 0.1, 0.1]\n")
    with pytest.raises(ConfigError, match="contain the origin"):
        load_actor_config(path)


TWO_STAGE_YAML = "stage_two:\n  bounds_lower: [-0.1, -0.1, -0.1]\n  bounds_upper: [0.1, 0.1, 0.1]\n"


@pytest.mark.parametrize("before, inside, error", [
    ("", "  stage_two: {bounds_lower: [-0.1, -0.1, -0.1], bounds_upper: [0.1, 0.1, 0.1]}\n", "two stages at most"),
    ("refine_open_approaches_m: 0.08\n", "", "are keys of stage_two"),
    ("", "  refine_open_approaches_m: -0.08\n", "refine_open_approaches_m must be >= 0"),
    ("", "  refine_max_tilt_deg: 200\n", "refine_max_tilt_deg must be in"),
    ("refine_closed_moves: true\n", "", "are keys of stage_two"),
    ("", "  refine_closed_moves: true\n", "refine_closed_moves adds the closed gripper's moves"),
    ("", "  refine_closed_below_width_m: 0.005\n", "set refine_closed_moves: true beside it"),
    ("", "  refine_closed_below_width_m: -0.005\n", "refine_closed_below_width_m must be >= 0"),
    ("refine_closed_below_width_m: 0.005\nrefine_closed_moves: true\nrefine_open_approaches_m: 0.08\n", "",
     "are keys of stage_two or stage_two_closed"),
    ("stage_two_closed: {bounds_lower: [-0.1, -0.1, -0.1], bounds_upper: [0.1, 0.1, 0.1],\n"
     "  stage_two: {bounds_lower: [-0.1, -0.1, -0.1], bounds_upper: [0.1, 0.1, 0.1]}}\n", "", "refiners of its own"),
    ("stage_two_closed: {bounds_lower: [0.0, -0.1, -0.1], bounds_upper: [0.1, 0.1, 0.1]}\n", "",
     "stage_two_closed bounds are relative"),
])
def test_a_bad_stage_two_says_what_is_wrong(tmp_path, before, inside, error):
    path = tmp_path / "two.yaml"
    path.write_text(before + TWO_STAGE_YAML + inside)
    with pytest.raises(ConfigError, match=error):
        load_actor_config(path)
