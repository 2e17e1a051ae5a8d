"""The vision tower's pre-training stage: held-out families pick the epoch, freezing holds through resume."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from racer_real.errors import ConfigError
from racer_real.supervisor import SupervisorConfig, train_supervisor
from racer_real.supervisor.config import TinyLlavaConfig, TrainSettings, VisionPretrainSettings
from racer_real.supervisor.data import corpus, samples_from_episodes
from racer_real.supervisor.model import build_tiny_llava, load_pretrained
from racer_real.supervisor.tokenizer import train_tokenizer
from racer_real.supervisor.train import VISION_FILE
from racer_real.supervisor.vision_pretrain import (_auc, _head_parts, _labels, _loss, _score, _split_families,
                                                   pretrain_vision_tower, vision_tower)

SMALL = TinyLlavaConfig(image_size=64, patch_size=16, vision_hidden=64, vision_layers=1, text_hidden=128,
                        text_layers=2, text_intermediate=344, vocab_size=512, max_positions=512)


@pytest.fixture(scope="module")
def samples(episodes):
    # Three families of two siblings each, as augmentation makes them.
    found = list(samples_from_episodes(episodes, "rich", image_size=(64, 64)))
    return [dataclasses.replace(s, family=f"demo_{int(s.episode_id[-1]) // 2}") for s in found]


def _tower_state(model) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in vision_tower(model).state_dict().items()}


def test_families_stay_whole(samples):
    train, val = _split_families(samples, 0.34, seed=0)
    assert train and val and len(train) + len(val) == len(samples)
    assert not {s.family for s in train} & {s.family for s in val}
    train, val = _split_families(samples, 0.0, seed=0)
    assert not val


def test_pretraining_learns_and_keeps_the_best_epoch(samples):
    torch.manual_seed(0)
    built = build_tiny_llava(SMALL, train_tokenizer(corpus(samples), vocab_size=SMALL.vocab_size))
    before = _tower_state(built.model)
    result = pretrain_vision_tower(built, samples, VisionPretrainSettings(epochs=6, batch_size=4, lr=3e-3,
                                                                         validation_fraction=0.34), progress=False)
    history = result.history
    assert len(history) == 6 and result.validation_images > 0 and result.validation_families == 1
    assert result.train_images + result.validation_images == sum(not s.ask_for_help for s in samples)
    assert history[-1]["train_loss"] < history[0]["train_loss"]
    scores = [h["val_directions"] for h in history]
    assert result.best_epoch == 1 + scores.index(max(scores))  # the first of the best
    assert result.summary()["vision_val_directions"] == max(scores)
    after = _tower_state(built.model)
    assert any(not torch.equal(before[k], after[k]) for k in before)
    assert all(p.requires_grad for p in vision_tower(built.model).parameters())  # freezing is the trainer's


def _wrecked(sample):
    """The cartoon of a catastrophic step does not differ from the others: here the object lies dark."""
    image = sample.image.copy()
    image[: image.shape[0] // 2] = 40
    return dataclasses.replace(sample, image=image)


def test_ruined_scenes_are_learned_once_each(samples):
    """The "ruin" target takes the catastrophic steps in (once each, though recipes repeat them) and learns
    to tell them apart; without one among the training families it says what to add."""
    shown = [_wrecked(s) if s.ask_for_help else s for s in samples]
    ruined = [s for s in shown if s.ask_for_help]
    assert ruined and len(ruined) < len(shown)
    torch.manual_seed(0)
    built = build_tiny_llava(SMALL, train_tokenizer(corpus(samples), vocab_size=SMALL.vocab_size))
    settings = VisionPretrainSettings(epochs=8, batch_size=4, lr=3e-3, validation_fraction=0.0, targets=("ruin",))
    result = pretrain_vision_tower(built, shown + ruined * 3, settings, progress=False)
    assert result.train_images == len(shown)
    assert result.history[-1]["train_loss"] < 0.2 * result.history[0]["train_loss"]
    assert result.best_epoch == 8  # no validation families: the last epoch
    with pytest.raises(ConfigError, match="ask-for-help"):
        pretrain_vision_tower(built, [s for s in shown if not s.ask_for_help], settings, progress=False)
    with pytest.raises(ConfigError, match="targets"):
        VisionPretrainSettings(epochs=3, targets=("ruin", "colour"))


def test_ruin_scores_pick_the_epoch(samples):
    """A held-out family's wreck is called, no other step is; beside the directions the epoch is theirs to
    pick, alone the balanced accuracy of ruined against the rest picks it, without validation the last."""
    shown = [_wrecked(s) if s.ask_for_help else s for s in samples]
    torch.manual_seed(0)
    built = build_tiny_llava(SMALL, train_tokenizer(corpus(samples), vocab_size=SMALL.vocab_size))
    settings = VisionPretrainSettings(epochs=3, batch_size=4, lr=3e-3, validation_fraction=0.34, targets=("ruin",))
    history = pretrain_vision_tower(built, shown, settings, progress=False).history
    assert history[-1]["val_ruin_recall"] == 1.0 and history[-1]["val_ruin_false"] == 0.0
    assert history[-1]["val_ruin_auc"] == 1.0
    assert all("val_directions" not in h and "val_gripper" not in h for h in history)

    assert _score({"val_directions": 0.4, "val_ruin_recall": 1.0, "val_ruin_false": 0.0}, epoch=1) == 0.4
    assert _score({"val_ruin_recall": 0.6, "val_ruin_false": 0.2}, epoch=1) == pytest.approx(0.7)
    assert _score({"val_ruin_false": 0.1}, epoch=1) == pytest.approx(0.45)  # no wreck held out: recall counts 0
    assert _score({"train_loss": 0.3}, epoch=5) == 5.0
    ranked = {"val_ruin_recall": 0.5, "val_ruin_false": 0.0, "val_ruin_auc": 0.9}
    assert _score(ranked, epoch=1, keep_by="ruin_ranking") == 0.9 and _score(ranked, epoch=1) == 0.75
    assert _score({"val_ruin_false": 0.1}, epoch=1, keep_by="ruin_ranking") == pytest.approx(0.45)  # no wreck
    both = {**ranked, "val_directions": 0.6}
    assert _score(both, epoch=1, keep_by="ruin_ranking_and_directions") == pytest.approx(0.75)
    assert _score(ranked, epoch=1, keep_by="ruin_ranking_and_directions") == 0.9  # no directions: the ranking
    with pytest.raises(ConfigError, match="first_directions"):
        VisionPretrainSettings(epochs=3, targets=("ruin",), keep_by="ruin_ranking_and_directions")
    assert _auc(np.array([3.0, 1.0, 2.0, 2.0]), np.array([True, False, True, False])) == pytest.approx(0.875)
    with pytest.raises(ConfigError, match="ruin_ranking"):
        VisionPretrainSettings(epochs=3, targets=("directions",), keep_by="ruin_ranking")
    with pytest.raises(ConfigError, match="keep_by"):
        VisionPretrainSettings(epochs=3, keep_by="best")


@pytest.mark.parametrize("target, learned", [("goal_directions", True), ("directions", False)])
def test_goal_directions_read_what_the_goal_names(samples, target, learned):
    """The same scenes, where one goal goes left and the other right: only a head per goal can tell them
    apart (held-out families included); two heads at once are refused."""
    told = [dataclasses.replace(s, goal=goal, next_instruction=f"Move {side} a little.")
            for s in samples if not s.ask_for_help for goal, side in (("go to the left", "left"),
                                                                       ("go to the right", "right"))]
    torch.manual_seed(0)
    built = build_tiny_llava(SMALL, train_tokenizer(corpus(samples), vocab_size=SMALL.vocab_size))
    settings = VisionPretrainSettings(epochs=4, batch_size=8, lr=3e-3, validation_fraction=0.34, targets=(target,))
    best = max(h["val_directions"] for h in pretrain_vision_tower(built, told, settings, progress=False).history)
    assert (best == 1.0) if learned else (best <= 0.5 + 1e-9)
    # A batch with no step for a direction head (a wreck, a goal no training step has) adds no loss.
    none = [dataclasses.replace(told[0], goal="go nowhere"), [s for s in samples if s.ask_for_help][0]]
    parts = _head_parts((target, "ruin"), n_goals=2)
    labels = _labels(none, goals=("go to the left", "go to the right"))
    loss = _loss(torch.zeros(2, parts["ruin"].stop), labels, parts)
    assert float(loss) == pytest.approx(2 * 0.6931 if target == "directions" else 0.6931, abs=1e-3)
    with pytest.raises(ConfigError, match="one of directions, goal_directions, first_directions"):
        VisionPretrainSettings(epochs=3, targets=("directions", "goal_directions"))


def test_first_directions_learn_on_first_steps_alone(samples):
    """A head per goal on first steps only: a later step's directions add no loss and are not scored; the
    head needs a first step that shows the scene, which a plain change never does."""
    goals = ("go to the left", "go to the right")
    # Each goal's first step goes its own way, its later steps the other way: scored on every step no head
    # could be right on both, scored on first steps alone one per goal is.
    told = [dataclasses.replace(s, goal=goal, next_instruction=f"Move {later if s.step_index else first} a little.")
            for s in samples if not s.ask_for_help
            for goal, first, later in zip(goals, ("left", "right"), ("right", "left"))]
    parts = _head_parts(("first_directions",), n_goals=2)
    first, later = next(s for s in told if s.step_index == 0), next(s for s in told if s.step_index > 0)
    assert float(_loss(torch.zeros(1, parts["first_directions"].stop), _labels([later], goals), parts)) == 0.0
    assert float(_loss(torch.zeros(1, parts["first_directions"].stop), _labels([first], goals), parts)) > 0.6
    torch.manual_seed(0)
    built = build_tiny_llava(SMALL, train_tokenizer(corpus(samples), vocab_size=SMALL.vocab_size))
    settings = VisionPretrainSettings(epochs=8, batch_size=8, lr=3e-3, validation_fraction=0.34,
                                      targets=("first_directions",))
    result = pretrain_vision_tower(built, told, settings, progress=False)
    assert max(h["val_directions"] for h in result.history) == 1.0
    with pytest.raises(ConfigError, match="scene_then_change"):
        SupervisorConfig(tiny=dataclasses.replace(SMALL, image_input="change"), vision_pretrain=settings)
    SupervisorConfig(tiny=dataclasses.replace(SMALL, image_input="scene_then_change"), vision_pretrain=settings)


def test_frozen_tower_survives_training_and_resume(samples, tmp_path):
    config = SupervisorConfig(tiny=SMALL, train=TrainSettings(batch_size=4, max_steps=6, lr=3e-3, warmup_steps=2,
                                                              checkpoint_every=3, max_new_tokens=12),
                              vision_pretrain=VisionPretrainSettings(epochs=2, batch_size=4, freeze=True,
                                                                     validation_fraction=0.34))
    result = train_supervisor(config, samples, tmp_path, progress=False)
    summary = json.loads((tmp_path / VISION_FILE).read_text())
    assert len(summary["history"]) == 2 and result.vision_pretrain["vision_best_epoch"] == summary["vision_best_epoch"]
    first = load_pretrained(tmp_path / "checkpoint-000003", "tiny_llava")
    last = load_pretrained(tmp_path, "tiny_llava")
    tower_first, tower_last = _tower_state(first.model), _tower_state(last.model)
    assert all(torch.equal(tower_first[k], tower_last[k]) for k in tower_first)  # the language model trained alone
    projector = "multi_modal_projector.linear_1.weight"
    assert not torch.equal(first.model.model.state_dict()[projector], last.model.model.state_dict()[projector])
    tower_size = sum(p.numel() for p in vision_tower(last.model).parameters())
    assert result.trainable_parameters == sum(p.numel() for p in last.model.parameters()) - tower_size

    longer = dataclasses.replace(config, train=dataclasses.replace(config.train, max_steps=8))
    resumed = train_supervisor(longer, samples, tmp_path, progress=False)
    assert resumed.resumed_from_step == 6 and resumed.trainable_parameters == result.trainable_parameters
    assert resumed.vision_pretrain == result.vision_pretrain  # read back, not run again
    again = _tower_state(load_pretrained(tmp_path, "tiny_llava").model)
    assert all(torch.equal(tower_last[k], again[k]) for k in again)

    # A full fine-tune of the saved model: no second stage, and the tower stays fixed.
    finetune = dataclasses.replace(longer, pretrained_dir=str(tmp_path), vision_pretrain=VisionPretrainSettings(
        freeze=True), train=dataclasses.replace(config.train, max_steps=2))
    tuned = train_supervisor(finetune, samples, tmp_path / "finetuned", progress=False)
    assert tuned.vision_pretrain == {} and not (tmp_path / "finetuned" / VISION_FILE).exists()
    tuned_tower = _tower_state(load_pretrained(tmp_path / "finetuned", "tiny_llava").model)
    assert all(torch.equal(tower_last[k], tuned_tower[k]) for k in tuned_tower)


def test_pretrained_models_bring_their_own_tower():
    with pytest.raises(ConfigError, match="vision_pretrain"):
        SupervisorConfig(pretrained_dir="somewhere", vision_pretrain=VisionPretrainSettings(epochs=3))
    with pytest.raises(ConfigError, match="validation_fraction"):
        VisionPretrainSettings(epochs=3, validation_fraction=1.0)
