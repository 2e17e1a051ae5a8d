"""Validation on held-out episodes: the actor's loss and waypoint errors, the supervisor's replies."""

from __future__ import annotations

import numpy as np
import torch

from racer_real.actor.config import ActorConfig
from racer_real.actor.data import ActorSample, collate
from racer_real.actor.inputs import ActorInputs
from racer_real.actor.language import LanguageEncoder
from racer_real.actor.losses import actor_loss
from racer_real.contracts import Waypoint
from racer_real.dataset.schema import grasp_angle_deg

_BATCH = 8


@torch.no_grad()
def validate_actor(model: torch.nn.Module, config: ActorConfig, encoder: LanguageEncoder,
                   samples: list[ActorSample], device: str = "cpu") -> dict:
    """Mean loss (no augmentation), translation error, rotation error (up to the gripper's half
    turn, as the reach check judges it) and gripper accuracy."""
    inputs = ActorInputs(config, encoder)
    was_training = model.training
    model.eval()
    losses, predicted = [], []
    gen = torch.Generator().manual_seed(0)  # same subsampling every validation
    for i in range(0, len(samples), _BATCH):
        chunk = samples[i:i + _BATCH]
        batch = collate(chunk, config.max_points, gen)
        outputs = model(**inputs.model_inputs(batch, device))
        loss, _ = actor_loss(outputs, inputs.targets(batch, device))
        losses.append(float(loss) * len(chunk))
        predicted += inputs.waypoints(outputs)
    model.train(was_training)
    return {"loss": sum(losses) / len(samples), **_waypoint_metrics(predicted, [s.target for s in samples])}


@torch.no_grad()
def validate_policy(policy, steps) -> dict:
    """A whole actor (both stages of a two-stage one) on held-out `ImitatedStep`s: the waypoint
    errors of `validate_actor`, from observations as the server would see them (no loss: the
    stages' outputs live in different frames)."""
    predicted = []
    for i in range(0, len(steps), _BATCH):
        chunk = steps[i:i + _BATCH]
        predicted += policy.predict_batch([s.observation for s in chunk], [s.goal for s in chunk],
                                          [s.instruction for s in chunk])
    return _waypoint_metrics(predicted, [s.action for s in steps])


def _waypoint_metrics(predicted: list[Waypoint], targets: list[Waypoint]) -> dict:
    trans_m = [float(np.linalg.norm(np.asarray(w.position) - np.asarray(t.position))) for w, t in zip(predicted, targets)]
    rot_deg = [grasp_angle_deg(np.asarray(w.quat_xyzw), np.asarray(t.quat_xyzw)) for w, t in zip(predicted, targets)]
    return {"translation_error_m": float(np.mean(trans_m)),
            "translation_within_2cm": float(np.mean(np.asarray(trans_m) < 0.02)),
            "rotation_error_deg": float(np.mean(rot_deg)),
            "gripper_accuracy": float(np.mean([w.gripper_open == t.gripper_open for w, t in zip(predicted, targets)])),
            "samples": len(predicted)}


def supervisor_replies(supervisor, samples, progress=None) -> list:
    """The supervisor's greedy reply to every sample (`progress`: an iterable wrapper, e.g. a bar)."""
    wrap = progress or (lambda items: items)
    return [supervisor.next_instruction(s.image, s.goal, s.prev_instruction, s.state_description, s.previous_image)
            for s in wrap(samples)]


def reply_metrics(samples, replies, object_names: tuple[str, ...] = ()) -> dict:
    """Assessment accuracy, instruction agreement (and its parts), ask-for-help recall on the
    catastrophic samples and false alarms on the others."""
    from racer_real.language.prompt import Assessment
    from racer_real.language.semantics import agreement_parts

    if not samples:
        return {}
    assessed, agree, help_hits, help_total, false_alarms = [], [], 0, 0, 0
    for s, out in zip(samples, replies, strict=True):
        if s.assessment is not Assessment.UNKNOWN:
            assessed.append(out.assessment is s.assessment)
        if s.ask_for_help:
            help_total += 1
            help_hits += out.ask_for_help
        else:
            false_alarms += out.ask_for_help
            agree.append(agreement_parts(out.next_instruction, s.next_instruction, object_names))
    metrics = {"samples": len(samples),
               "instruction_agreement": float(np.mean([all(a.values()) for a in agree])) if agree else float("nan"),
               "assessment_accuracy": float(np.mean(assessed)) if assessed else float("nan")}
    for part in ("directions", "gripper", "objects"):  # which part of the instruction the misses get wrong
        metrics[f"{part}_agreement"] = float(np.mean([a[part] for a in agree])) if agree else float("nan")
    if help_total:
        metrics["ask_for_help_recall"] = help_hits / help_total
        metrics["catastrophic_samples"] = help_total
    if len(samples) > help_total:
        metrics["false_help_rate"] = false_alarms / (len(samples) - help_total)
    return metrics


def validate_supervisor(supervisor, samples, object_names: tuple[str, ...] = ()) -> dict:
    """Greedy replies on held-out samples, scored by `reply_metrics`."""
    return reply_metrics(samples, supervisor_replies(supervisor, samples), object_names)
