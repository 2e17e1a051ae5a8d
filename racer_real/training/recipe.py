"""`Recipe`: what `train` and `finetune` train on and how, loaded from a YAML under `training/`.

A recipe names the actor and supervisor configs (YAML files next to it) with overrides on top,
the tasks, the instruction field the actor is conditioned on (the paper's ablations), which
transitions it imitates, the validation split and the thread policy. The RVT baseline is a
recipe too: `supervisor_config: ""`, `instruction_field: none`, `transitions: [expert]`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from racer_real.actor.config import ActorConfig, load_actor_config
from racer_real.config import deep_merge, load_dataclass, load_yaml_file
from racer_real.errors import ConfigError, closest_names
from racer_real.supervisor.config import VARIANTS, SupervisorConfig, load_supervisor_config

#: Actor language: an annotated field, the heuristic template, or "none" (the goal stands in for
#: the instruction: RVT's language, and what the backend sends when there is no supervisor).
INSTRUCTION_FIELDS = (*VARIANTS, "heuristic", "none")
REWORDABLE_FIELDS = ("rich", "rich_no_failure_analysis")  # the template draws these from phrasings
#: Transitions the actor may imitate. A perturbation's action is the injected mistake and a
#: catastrophic step has no action, so those two are never imitated.
TRAINABLE_TRANSITIONS = ("expert", "intermediate", "recovery")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Recipe:
    name: str
    actor_config: str  # actor YAML; a relative path is relative to the recipe file's folder
    supervisor_config: str = ""  # supervisor YAML; "" trains no supervisor (the RVT baseline)
    # Merged key by key onto those YAMLs, e.g. {train: {steps: 400}}. When fine-tuning from a sim
    # checkpoint the model sizes come from the checkpoint and only these overrides apply.
    actor_overrides: dict[str, Any] = dataclasses.field(default_factory=dict)
    supervisor_overrides: dict[str, Any] = dataclasses.field(default_factory=dict)
    # `finetune --scratch` only: merged on top of the above ({actor: {...}, supervisor: {...}}), e.g.
    # a from-scratch learning rate where the from-sim run fine-tunes gently.
    scratch_overrides: dict[str, Any] = dataclasses.field(default_factory=dict)
    tasks: tuple[str, ...] = ()  # episodes of these tasks only; () = every task in the store
    instruction_field: str = "rich"  # one of INSTRUCTION_FIELDS (the supervisor learns this variant too)
    transitions: tuple[str, ...] = TRAINABLE_TRANSITIONS  # what the actor imitates (RVT: expert only)
    actor_epochs: float = 0.0  # > 0: actor steps = ceil(epochs * samples / global batch), replacing train.steps (each stage's)
    # Repeat each task's actor samples round(largest task's count / its own) times, so a task the
    # augmentation kept few episodes of (push_buttons: a tenth of data/aug120's steps) is not
    # drowned out. Stage two crops from the unrepeated steps; actor_epochs count the repeats.
    balance_tasks: bool = False
    # Each actor sample whose target lies more than `far_target_m` from the gripper across the table
    # (x, y) this many times per epoch, before balancing. Those are the approaches to the next object
    # (a third of the expert steps), where the instruction's object must be found in the scene; the
    # lifts, descents and grasps start right above or at their target, and the actor fits them first
    # (`python -m racer_real.evaluation.keyframes` shows the difference per keyframe).
    far_target_repeats: int = 1
    far_target_m: float = 0.08
    # Each correction the actor imitates (a `recovery` or `intermediate` step: the move back after a
    # miss) this many times per epoch, before balancing. A few hundred recoveries of the actor's own
    # misses (`augment --mistakes-from`) are a few percent of the demos' steps.
    recovery_repeats: int = 1
    # An augmented episode replays its demo's expert steps around the mistake and the recovery. With
    # the demos in the same store (e.g. `dataset merge` of the augmentation into the demos), imitate
    # those steps once, from the demo, and only the augmentation's own steps from the augmented
    # episode: the few augmented scenes do not outweigh the demos', nor fill the memory twice.
    expert_steps_once: bool = False
    # `finetune --replay STORE`: the steps of STORE of these transitions join the actor's training
    # steps (never its validation). Fine-tuning a sim actor on a few real demos alone unlearns what
    # only its sim data taught, e.g. the corrections from its own misses; replaying those keeps it.
    replay_transitions: tuple[str, ...] = ("recovery", "intermediate")
    # With --replay: each of the store's own steps (both stages' samples) this many times per epoch,
    # before balancing, so ~140 real approach crops are not drowned by thousands of replayed sim ones.
    store_repeats: int = 1
    # Each repeat of a step in an epoch (the repeats above and balance_tasks) after the first is told
    # its move in the next of this many other wordings, the template annotator's phrasings drawn anew
    # (rich instructions only): a few real demos then teach the move rather than its words, and the
    # same weights told other words scored 61.2% and 52.5% (docs/evaluation.md). 0 = as stored.
    rewordings: int = 0
    # Each catastrophic (ask-for-help) supervisor sample this many times per epoch: they are ~2% of
    # the steps even in an ask-for-help augmented store, and a miss there ends in a wrecked scene.
    supervisor_help_repeats: int = 1
    # Each catastrophic step of the `train --wrecks` store this many times per epoch among the language
    # model's samples too (0: the vision tower's ruin stage alone sees them): the language model otherwise
    # learns to ask for help from the training split's own wrecks only (152 in data/aug240help, 38 of them fruit).
    supervisor_wreck_repeats: int = 0
    validation_fraction: float = 0.1  # share of episodes held out (at least one when > 0)
    validate_every: int = 100  # actor steps between validations (each is also a resumable checkpoint)
    validation_samples: int = 48  # actor validation samples scored each time (the first N held out)
    supervisor_validation_samples: int = 16  # held-out samples the supervisor generates for at the end
    supervisor_image_px: int = 224  # front images are resized to this square before training (memory); 0 keeps them
    torch_threads: int = 1  # 1 on a shared CPU (see racer_real.training.threads), 0 = torch's default
    seed: int = 0  # the validation split; the model seeds are the configs' own

    def __post_init__(self):
        if not self.name or not self.actor_config:
            raise ConfigError("a recipe needs a name and an actor_config (an actor YAML under training/)")
        if self.instruction_field not in INSTRUCTION_FIELDS:
            raise ConfigError(f"unknown instruction_field {self.instruction_field!r}; "
                              f"{closest_names(self.instruction_field, INSTRUCTION_FIELDS)}")
        if self.supervisor_config and self.instruction_field not in VARIANTS:
            raise ConfigError(f"instruction_field {self.instruction_field!r} has no supervisor variant: use one of "
                              f"{VARIANTS}, or set supervisor_config: '' for an actor-only recipe")
        if not self.transitions:
            raise ConfigError("transitions must name at least one of " + ", ".join(TRAINABLE_TRANSITIONS))
        for t in (*self.transitions, *self.replay_transitions):
            if t not in TRAINABLE_TRANSITIONS:
                raise ConfigError(f"transition {t!r} cannot be imitated; {closest_names(t, TRAINABLE_TRANSITIONS)}")
        if not 0 <= self.validation_fraction < 1 or self.actor_epochs < 0:
            raise ConfigError("validation_fraction must lie in [0, 1) and actor_epochs be >= 0")
        if min(self.validate_every, self.validation_samples, self.supervisor_help_repeats, self.far_target_repeats,
               self.recovery_repeats, self.store_repeats) < 1:
            raise ConfigError("validate_every, validation_samples, supervisor_help_repeats, far_target_repeats, "
                              "recovery_repeats and store_repeats must be >= 1")
        if self.rewordings < 0 or self.supervisor_wreck_repeats < 0:
            raise ConfigError(f"rewordings and supervisor_wreck_repeats must be >= 0, got {self.rewordings} and "
                              f"{self.supervisor_wreck_repeats}")
        if self.rewordings and self.instruction_field not in REWORDABLE_FIELDS:
            raise ConfigError(f"rewordings reword the template's rich instructions: instruction_field must be one "
                              f"of {REWORDABLE_FIELDS}, got {self.instruction_field!r}")
        if self.far_target_m <= 0:
            raise ConfigError(f"far_target_m must be > 0 metres, got {self.far_target_m}")
        if min(self.supervisor_validation_samples, self.torch_threads, self.supervisor_image_px) < 0:
            raise ConfigError("supervisor_validation_samples, supervisor_image_px and torch_threads must be >= 0")
        unknown = set(self.scratch_overrides) - {"actor", "supervisor"}
        if unknown:
            raise ConfigError(f"scratch_overrides takes 'actor' and 'supervisor' only, got {sorted(unknown)}")

    @property
    def has_supervisor(self) -> bool:
        return bool(self.supervisor_config)

    def actor(self, scratch: bool = False) -> ActorConfig:
        return load_actor_config(self.actor_config, self._overrides("actor", scratch))

    def supervisor(self, scratch: bool = False) -> SupervisorConfig:
        overrides = self._overrides("supervisor", scratch)
        overrides = deep_merge(overrides, {"train": {"variant": self.instruction_field}})
        return load_supervisor_config(self.supervisor_config, overrides)

    def _overrides(self, part: str, scratch: bool) -> dict:
        base = dict(getattr(self, f"{part}_overrides"))
        return deep_merge(base, self.scratch_overrides.get(part, {})) if scratch else base

    def adapt_actor(self, pretrained: ActorConfig) -> ActorConfig:
        """The fine-tuning config of a pretrained actor: its sizes, this recipe's overrides."""
        from racer_real.config import to_plain

        return load_dataclass(ActorConfig, deep_merge(to_plain(pretrained), self.actor_overrides),
                              where=f"recipe {self.name}: actor_overrides")

    def adapt_supervisor(self, pretrained: SupervisorConfig, pretrained_dir: str) -> SupervisorConfig:
        """The fine-tuning config of a pretrained supervisor saved in `pretrained_dir`."""
        from racer_real.config import to_plain

        # The pretrained tower is in the checkpoint: its pre-training stage does not run again.
        data = deep_merge(to_plain(pretrained), {"vision_pretrain": {"epochs": 0}})
        data = deep_merge(data, self.supervisor_overrides)
        data = deep_merge(data, {"pretrained_dir": pretrained_dir, "train": {"variant": self.instruction_field}})
        return load_dataclass(SupervisorConfig, data, where=f"recipe {self.name}: supervisor_overrides")


def load_recipe(path: str | Path, overrides: dict | None = None) -> Recipe:
    """Load a recipe YAML; its actor/supervisor config paths are resolved against its folder."""
    path = Path(path)
    recipe = load_yaml_file(Recipe, path, overrides)

    def resolve(name: str) -> str:
        if not name:
            return ""
        p = Path(name)
        p = p if p.is_absolute() else path.parent / p
        if not p.is_file():
            raise ConfigError(f"{path}: config file {name!r} not found (looked for {p})")
        return str(p.resolve())

    return dataclasses.replace(recipe, actor_config=resolve(recipe.actor_config),
                               supervisor_config=resolve(recipe.supervisor_config))
