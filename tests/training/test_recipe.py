"""Every shipped recipe loads and builds its configs; bad recipes fail with errors that say what to fix."""

import dataclasses

import pytest

from racer_real.errors import ConfigError
from racer_real.training.recipe import load_recipe

from training_support import TRAINING_DIR, write_recipe

SHIPPED = ("racer_tiny", "racer_paper", "finetune_tiny", "finetune_paper", "rvt_baseline_tiny", "racer_tiny_long",
           "racer_tiny_hour", "finetune_quickstart", "finetune_hour", "supervisor_only_hour", "rvt_baseline_hour",
           "finetune_rvt_dagger_control", "supervisor_help_scratch", "supervisor_help_double", "supervisor_help_scenes",
           "supervisor_help_two_seeds", "supervisor_help_vision", "supervisor_help_mismatch",
           "supervisor_help_ruin", "supervisor_help_change",
           "supervisor_help_change_dirs", "supervisor_help_change_ranked", "supervisor_help_first_look",
           "supervisor_help_wreck_words", "supervisor_help_wreck_words_half")
DAGGER = ("finetune_rvt_dagger",)  # the RVT baseline's language, and the recoveries from its own misses
# No supervisor, the annotated instructions as given.
ACTOR_ONLY = ("actor_only_tiny", "actor_only_continue", "actor_only_hour", "actor_two_stage_hour", "actor_crop_hour",
              "actor_demos_hour", "actor_demos_far_hour", "actor_demos_far_long", "actor_racer_mix",
              "actor_two_stage_long", "actor_approach_yaw", "actor_dagger", "finetune_dagger", "actor_dagger_colour",
              "actor_approach_yaw_colour", "finetune_dagger_gentle_two", "actor_refine_closed_colour",
              "finetune_dagger_closed", "finetune_dagger_mix_two", "actor_refine_presses_colour",
              "finetune_dagger_presses", "finetune_dagger_reworded",
              "finetune_dagger_reworded_base")
# More epochs of a trained tiny supervisor, in full.
CONTINUE = ("supervisor_continue", "supervisor_help", "supervisor_help_repeat", "supervisor_help_continue")


@pytest.mark.parametrize("name", SHIPPED + ACTOR_ONLY + CONTINUE + DAGGER)
def test_shipped_recipe_builds_its_configs(name):
    recipe = load_recipe(TRAINING_DIR / f"{name}.yaml")
    actor = recipe.actor()
    assert actor.train.steps >= 1
    if name in CONTINUE:
        for trained_by in ("racer_tiny_hour", "supervisor_help_vision"):
            trained = load_recipe(TRAINING_DIR / f"{trained_by}.yaml").supervisor()
            adapted = recipe.adapt_supervisor(trained, "/runs/sim/supervisor")
            assert adapted.pretrained_dir == "/runs/sim/supervisor" and not adapted.lora.enabled
            assert adapted.tiny == trained.tiny and adapted.train.lr < trained.train.lr
            # The pretrained tower comes with the checkpoint: no second pre-training stage.
            assert adapted.vision_pretrain.epochs == 0
        return
    if name in ACTOR_ONLY:
        assert not recipe.has_supervisor and recipe.instruction_field == "rich"
        if actor.stage_two is not None:  # finer than stage one, and its crop fits in the scene
            assert actor.stage_two.voxel_m < actor.voxel_m and actor.stage_two.bounds.size.max() < actor.bounds.size.min()
        return
    if name in DAGGER:
        assert not recipe.has_supervisor and recipe.instruction_field == "none" and "recovery" in recipe.transitions
        return
    if not recipe.has_supervisor:
        assert recipe.instruction_field == "none" and recipe.transitions == ("expert",)
        return
    if name.startswith("finetune"):  # from-sim: the sim checkpoint's supervisor, adapted by the overrides
        pretrained = load_recipe(TRAINING_DIR / ("racer_paper.yaml" if name.endswith("paper") else "racer_tiny.yaml"),
                                 {"supervisor_overrides": {"pretrained_dir": "/models/llava"}}).supervisor()
        adapted = recipe.adapt_supervisor(pretrained, "/runs/sim/supervisor")
        assert adapted.pretrained_dir == "/runs/sim/supervisor" and adapted.lora.enabled
        assert adapted.tiny == pretrained.tiny
        if not name.endswith("paper"):
            assert not recipe.supervisor(scratch=True).lora.enabled
        return
    if name.endswith("paper"):  # LLaVA-NeXT comes from a local folder the user names
        with pytest.raises(ConfigError, match="pretrained_dir"):
            recipe.supervisor()
        supervisor = load_recipe(TRAINING_DIR / f"{name}.yaml",
                                 {"supervisor_overrides": {"pretrained_dir": "/models/llava"}}).supervisor()
        assert supervisor.architecture == "llava_next" and supervisor.lora.enabled
        assert (supervisor.lora.r, supervisor.lora.alpha) == (128, 256)
    else:
        assert recipe.supervisor().train.variant == recipe.instruction_field


def test_the_dagger_stage_one_is_what_approach_yaw_trains_a_second_stage_on():
    """docs/training.md: a copy of an actor_dagger checkpoint gets approach_yaw's stage two without
    retraining stage one (`_adopt_trained_stages` compares the configs)."""
    dagger = load_recipe(TRAINING_DIR / "actor_dagger.yaml")
    two_stage = load_recipe(TRAINING_DIR / "actor_approach_yaw.yaml").actor()
    assert dagger.actor() == dataclasses.replace(two_stage, stage_two=None)
    assert dagger.recovery_repeats > 1 and dagger.expert_steps_once and "recovery" in dagger.transitions


def test_the_colour_jittered_dagger_recipes_differ_from_the_measured_ones_in_colour_only():
    """actor_dagger_colour = actor_dagger + colour jitter; its stage one is what approach_yaw_colour
    trains a second stage on, and that second stage is approach_yaw's + the same jitter."""
    colour = {"colour_brightness": 0.25, "colour_saturation": 0.3, "colour_hue_deg": 15.0, "colour_channel_gain": 0.1}

    def jittered(config):
        return dataclasses.replace(config, train=dataclasses.replace(config.train, **colour))

    dagger, dagger_colour = (load_recipe(TRAINING_DIR / f"{n}.yaml") for n in ("actor_dagger", "actor_dagger_colour"))
    assert dagger_colour.actor() == jittered(dagger.actor())
    assert dataclasses.replace(dagger_colour, name=dagger.name, actor_overrides=dagger.actor_overrides) == dagger
    yaw, yaw_colour = (load_recipe(TRAINING_DIR / f"{n}.yaml").actor()
                       for n in ("actor_approach_yaw", "actor_approach_yaw_colour"))
    assert dataclasses.replace(yaw_colour, stage_two=None) == dagger_colour.actor()
    assert yaw_colour.stage_two == jittered(yaw.stage_two)
    # The closed moves' stage two: the same first stage (a copy of its checkpoint trains stage two only)
    closed = load_recipe(TRAINING_DIR / "actor_refine_closed_colour.yaml").actor()
    assert dataclasses.replace(closed, stage_two=None) == dagger_colour.actor() and closed.stage_two.refine_closed_moves
    assert dataclasses.replace(closed.stage_two, refine_closed_moves=False,
                               train=yaw_colour.stage_two.train) == yaw_colour.stage_two
    tune, tune_closed = (load_recipe(TRAINING_DIR / f"{n}.yaml").actor() for n in ("finetune_dagger",
                                                                                   "finetune_dagger_closed"))
    assert dataclasses.replace(tune_closed, stage_two=None) == dataclasses.replace(tune, stage_two=None)
    assert tune_closed.stage_two == dataclasses.replace(tune.stage_two, refine_closed_moves=True)
    # The presses' refiner beside stage two: the other stages as trained, so a copy trains it alone.
    presses, mix, tune_presses = (load_recipe(TRAINING_DIR / f"{n}.yaml").actor() for n in (
        "actor_refine_presses_colour", "finetune_dagger_mix_two", "finetune_dagger_presses"))
    assert dataclasses.replace(presses, stage_two_closed=None) == yaw_colour
    assert dataclasses.replace(tune_presses, stage_two_closed=None) == mix
    for refiner in (presses.stage_two_closed, tune_presses.stage_two_closed):
        assert refiner.refine_closed_moves and 0 < refiner.refine_closed_below_width_m < 0.01
    # The reworded fine-tune: finetune_dagger_presses in full, each real crop's repeats in other words.
    reworded, plain = (load_recipe(TRAINING_DIR / f"{n}.yaml") for n in ("finetune_dagger_reworded",
                                                                          "finetune_dagger_presses"))
    assert reworded.actor() == tune_presses and reworded.rewordings == reworded.store_repeats - 1
    assert dataclasses.replace(reworded, name=plain.name, rewordings=0) == plain
    base, dagger = (load_recipe(TRAINING_DIR / f"{n}.yaml") for n in ("finetune_dagger_reworded_base",
                                                                       "finetune_dagger"))
    assert dataclasses.replace(base, name=dagger.name, rewordings=0) == dagger and base.rewordings == 7
    one = base.actor()  # the refiners' recipe keeps the base's stage one (its steps: the base's 6 epochs)
    assert dataclasses.replace(reworded.actor(), stage_two=None, stage_two_closed=None) == dataclasses.replace(
        one, stage_two=None, train=dataclasses.replace(one.train, steps=4080))


def test_paper_recipes_carry_the_papers_numbers():
    pre = load_recipe(TRAINING_DIR / "racer_paper.yaml", {"supervisor_overrides": {"pretrained_dir": "/m"}})
    assert pre.actor().width == 512 and len(pre.actor().views) == 5
    assert (pre.supervisor().train.epochs, pre.supervisor().train.lr) == (2, 2e-5)
    ft = load_recipe(TRAINING_DIR / "finetune_paper.yaml", {"supervisor_overrides": {"pretrained_dir": "/m"}})
    t = ft.actor().train
    assert (ft.actor_epochs, t.lr, t.batch_size, t.optimizer) == (15, 1.5e-3, 24, "lamb")
    s = ft.supervisor().train
    assert (s.epochs, s.lr, s.batch_size) == (2, 1e-5, 32)


def test_scratch_overrides_apply_only_to_scratch():
    recipe = load_recipe(TRAINING_DIR / "finetune_tiny.yaml")
    assert recipe.supervisor_overrides["lora"]["enabled"] is True
    assert recipe.supervisor(scratch=True).lora.enabled is False


@pytest.mark.parametrize("fields, message", [
    ({"instruction_field": "richer"}, "closest|rich"),
    ({"transitions": ["perturbation"]}, "cannot be imitated"),
    ({"instruction_field": "none"}, "no supervisor variant"),
    ({"validation_fraction": 1.5}, "validation_fraction"),
    ({"scratch_overrides": {"actr": {}}}, "scratch_overrides"),
    ({"supervisor_help_repeats": 0}, "supervisor_help_repeats"),
    ({"supervisor_wreck_repeats": -1}, "supervisor_wreck_repeats"),
    ({"far_target_repeats": 0}, "far_target_repeats"),
    ({"recovery_repeats": 0}, "recovery_repeats"),
    ({"far_target_m": 0.0}, "far_target_m must be > 0"),
])
def test_bad_recipes_name_the_problem(tmp_path, fields, message):
    with pytest.raises(ConfigError, match=message):
        load_recipe(write_recipe(tmp_path, "bad", **fields))


def test_missing_config_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="nope.yaml"):
        load_recipe(write_recipe(tmp_path, "bad", actor_config="nope.yaml"))


def test_the_dagger_fine_tune_keeps_the_sim_architecture_and_scratch_builds_it():
    sim = load_recipe(TRAINING_DIR / "actor_approach_yaw.yaml").actor()  # runs/dagger_two's config
    recipe = load_recipe(TRAINING_DIR / "finetune_dagger.yaml")

    def architecture(config):
        return dataclasses.replace(config, train=None, stage_two=dataclasses.replace(config.stage_two, train=None))

    for tuned in (recipe.adapt_actor(sim), recipe.actor(scratch=True)):
        assert architecture(tuned) == architecture(sim)
    tuned, scratch = recipe.adapt_actor(sim), recipe.actor(scratch=True)
    assert tuned.train.lr == tuned.stage_two.train.lr < sim.train.lr == scratch.train.lr == scratch.stage_two.train.lr
    assert recipe.actor_epochs > 0 and recipe.replay_transitions == ("recovery", "intermediate")


def test_every_recipe_is_tested():
    model_configs = {"actor_tiny", "actor_paper", "supervisor_tiny", "supervisor_paper"}
    assert {p.stem for p in TRAINING_DIR.glob("*.yaml")} - model_configs == set(SHIPPED + ACTOR_ONLY + CONTINUE + DAGGER)
