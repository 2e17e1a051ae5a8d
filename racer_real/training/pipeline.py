"""`pretrain` and `finetune`: actor then supervisor into one RACER checkpoint folder, resumably.

The actor trains in pieces of `recipe.validate_every` steps: each piece is one `train_actor`
call that resumes from the checkpoint the last one wrote, then the held-out episodes are scored.
So a killed run, or one split with `stop_after`, continues from the last piece's step, and
the validation history (`actor/validation.json`) survives it. Under `torchrun` the actor trains
with DDP on every rank; the supervisor trains on rank 0 only (one process fits LoRA on one GPU).

Fine-tuning from a sim checkpoint seeds the run's actor checkpoint at step 0 with the sim
weights (and a fresh optimizer for the fine-tuning recipe), after which it is an ordinary run.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import math
import os
import time
from pathlib import Path

import numpy as np
import torch

from racer_real.actor.checkpoint import (CONFIG, load_checkpoint, load_config, load_train_state,
                                         save_checkpoint, save_config)
from racer_real.actor.config import REFINER_KEYS, ActorConfig
from racer_real.actor.data import ActorSample
from racer_real.actor.language import build_language_encoder
from racer_real.actor.optim import build_optimizer, warmup_cosine
from racer_real.actor.policy import ActorPolicy
from racer_real.actor.train import train_actor
from racer_real.config import atomic_write_text, load_yaml_file, to_plain
from racer_real.errors import ConfigError, DatasetError
from racer_real.training.checkpoint import RacerCheckpoint
from racer_real.training.data import (ImitatedStep, Split, actor_samples, balance_tasks, first_step_samples,
                                     imitated_steps, load_split, repeat_corrections, repeat_far_targets, repeat_help,
                                     repeat_store_steps, scene_object_names, stage_two_samples, stage_two_steps,
                                     supervisor_samples, training_steps, vary_wordings, wreck_samples)
from racer_real.training.recipe import Recipe
from racer_real.training.threads import torch_threads
from racer_real.training.validate import validate_actor, validate_policy, validate_supervisor

logger = logging.getLogger(__name__)
VALIDATION_FILE = "validation.json"


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrainingReport:
    out_dir: Path
    mode: str  # "pretrain", "finetune_from_sim" or "finetune_scratch"
    actor_start_step: int  # where this call's actor training began (> 0 after a resume)
    actor_step: int  # where it stopped
    actor_total_steps: int
    finished: bool  # False when stopped early by `stop_after` or one --part is still missing; run again
    card: dict  # the model card (also in out_dir/model_card.json)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ActorData:
    """The actor's training and validation samples, and the steps they came from (stage two crops
    its own samples from those, and the whole actor is validated on them)."""

    train_steps: list[ImitatedStep]
    val_steps: list[ImitatedStep]
    train: list[ActorSample]  # empty when built without samples
    val: list[ActorSample]
    train_count: int  # training samples per epoch (balanced), built or not

    @classmethod
    def build(cls, split: Split, config: ActorConfig, recipe: Recipe, samples: bool = True) -> "ActorData":
        """`samples=False` keeps only the steps: the supervisor part needs the counts, not the point
        clouds, which are most of the memory (about 2 MB per sample)."""
        return cls.from_steps(training_steps(split, recipe),
                              spread(imitated_steps(split.validation, recipe), recipe.validation_samples),
                              config, recipe, samples)

    @classmethod
    def from_steps(cls, train_steps: list[ImitatedStep], val_steps: list[ImitatedStep], config: ActorConfig,
                   recipe: Recipe, samples: bool = True) -> "ActorData":
        """`build` from steps already chosen (the clouds of steps first counted without them)."""
        train = actor_samples(train_steps, config) if samples else list(train_steps)  # steps stand in to count
        tasks, steps = [s.task for s in train_steps], train_steps
        if recipe.store_repeats > 1:
            repeat = functools.partial(repeat_store_steps, steps=steps, times=recipe.store_repeats)
            train, tasks, steps = repeat(train), repeat(tasks), repeat(steps)
        if recipe.recovery_repeats > 1:
            repeat = functools.partial(repeat_corrections, steps=steps, times=recipe.recovery_repeats)
            train, tasks, steps = repeat(train), repeat(tasks), repeat(steps)
        if recipe.far_target_repeats > 1:
            repeat = functools.partial(repeat_far_targets, steps=steps, times=recipe.far_target_repeats,
                                       far_m=recipe.far_target_m)
            train, tasks = repeat(train), repeat(tasks)
        if recipe.balance_tasks:
            train = balance_tasks(train, tasks)
        if samples:
            train = vary_wordings(train)
        return cls(train_steps=train_steps, val_steps=val_steps, train=train if samples else [],
                   val=actor_samples(val_steps, config) if samples else [], train_count=len(train))


def spread(items: list, n: int) -> list:
    """`n` items evenly spaced through `items` (all when fewer): validation sees every held-out
    episode and phase, not just the first episode's steps."""
    if len(items) <= n:
        return list(items)
    return [items[i] for i in np.linspace(0, len(items) - 1, n).round().astype(int)]


def _rank() -> int:
    return int(os.environ.get("RANK", "0"))


PARTS = ("both", "actor", "supervisor")


def pretrain(recipe: Recipe, store: str | Path, out_dir: str | Path, *, stop_after: int | None = None,
             progress: bool = True, part: str = "both", wrecks: str | Path | None = None,
             first_steps: str | Path | None = None) -> TrainingReport:
    """Train actor and supervisor from random weights on `store` (a sim store, usually augmented).

    `part` trains one of them only, so the two can train at once (two processes, two cores or
    machines) into the same folder; the folder is servable once both are done. `wrecks`: a store
    whose catastrophic steps join the supervisor's vision stage on `ruin` (and nothing else); `first_steps`:
    a store whose first steps join the supervisor's training samples (more scenes per goal)."""
    return _run(recipe, store, out_dir, "pretrain", recipe.actor(), recipe.supervisor() if recipe.has_supervisor
                else None, None, stop_after, progress, part, wrecks=wrecks, first_steps=first_steps)


def finetune(recipe: Recipe, store: str | Path, out_dir: str | Path, *, from_sim: str | Path | None,
             stop_after: int | None = None, progress: bool = True, part: str = "both",
             replay: str | Path | None = None) -> TrainingReport:
    """Fine-tune the checkpoint `from_sim` on `store` (None: the same recipe from scratch, the comparison).
    `replay`: a store (e.g. the sim data) whose steps of `recipe.replay_transitions` the actor also trains on."""
    if from_sim is None:
        return _run(recipe, store, out_dir, "finetune_scratch", recipe.actor(scratch=True),
                    recipe.supervisor(scratch=True) if recipe.has_supervisor else None, None, stop_after, progress,
                    part, replay)
    sim = RacerCheckpoint(from_sim).check()
    if Path(from_sim).resolve() == Path(out_dir).resolve():
        raise ConfigError("finetune --out must differ from --from-sim: the sim checkpoint is kept as it is")
    sim_actor, _, _ = load_checkpoint(sim.actor_dir)
    supervisor = None
    if recipe.has_supervisor:
        if not sim.has_supervisor:
            raise ConfigError(f"{from_sim} has no supervisor to fine-tune; use an actor-only recipe "
                              "(supervisor_config: '') or a checkpoint trained with one")
        from racer_real.supervisor.config import SupervisorConfig
        from racer_real.supervisor.train import CONFIG_FILE

        saved = load_yaml_file(SupervisorConfig, sim.supervisor_dir / CONFIG_FILE)
        supervisor = recipe.adapt_supervisor(saved, str(sim.supervisor_dir.resolve()))
    return _run(recipe, store, out_dir, "finetune_from_sim", recipe.adapt_actor(sim_actor), supervisor,
                sim, stop_after, progress, part, replay)


def _run(recipe: Recipe, store, out_dir, mode: str, actor_config: ActorConfig, supervisor_config, sim,
         stop_after: int | None, progress: bool, part: str = "both", replay=None, wrecks=None,
         first_steps=None) -> TrainingReport:
    if part not in PARTS:
        raise ConfigError(f"--part must be one of {PARTS}, got {part!r}")
    if wrecks is not None and (supervisor_config is None or "ruin" not in supervisor_config.vision_pretrain.targets
                               or not supervisor_config.vision_pretrain.epochs):
        raise ConfigError(f"--wrecks feeds the supervisor's vision stage on 'ruin'; recipe {recipe.name} has none "
                          "(vision_pretrain.epochs > 0, targets holding ruin: training/supervisor_help_ruin.yaml)")
    if wrecks is None and recipe.supervisor_wreck_repeats and part != "actor":
        raise ConfigError(f"recipe {recipe.name} repeats the wrecks of --wrecks STORE for the language model "
                          f"(supervisor_wreck_repeats: {recipe.supervisor_wreck_repeats}): pass --wrecks")
    if first_steps is not None and supervisor_config is None:
        raise ConfigError(f"--first-steps feeds the supervisor; recipe {recipe.name} trains none")
    if part == "supervisor" and supervisor_config is None:
        raise ConfigError(f"recipe {recipe.name} trains no supervisor (supervisor_config: ''): nothing for --part supervisor")
    out = RacerCheckpoint(out_dir)
    out.root.mkdir(parents=True, exist_ok=True)
    with torch_threads(recipe.torch_threads):
        t0 = time.perf_counter()
        split = load_split(store, recipe, replay)
        data = ActorData.build(split, actor_config, recipe, samples=False)
        if not data.train_steps:
            raise DatasetError(f"{store}: no steps of transition types {list(recipe.transitions)} to train the actor on")
        actor_config = _with_epochs(actor_config, recipe, data)
        # Stage one's samples (a cloud per step, most of the data time) only while it has steps left:
        # a two-stage run on top of a trained stage one, or resumed inside stage two, crops its own.
        state = load_train_state(out.actor_dir)
        if part != "supervisor" and (state is None or state["step"] < actor_config.train.steps):
            data = ActorData.from_steps(data.train_steps, data.val_steps, actor_config, recipe)
        data_s = time.perf_counter() - t0
        out.write_recipe(recipe)
        metrics, wall, sup_counts = {}, {}, None
        if part != "supervisor":
            actor = _train_actor(recipe, actor_config, data, out, sim, stop_after, progress)
            if actor["step"] > actor["start"]:  # re-run when finished, it trained nothing: keep the card's numbers
                metrics["actor"], wall["actor"], wall["data"] = actor["metrics"], actor["wall_s"], data_s
        if supervisor_config is not None and _rank() == 0 and (
                part == "supervisor" or (part == "both" and actor["step"] >= actor_config.total_steps)):
            sup = _train_supervisor(recipe, supervisor_config, split, out, progress, wrecks, first_steps)
            metrics["supervisor"], wall["supervisor"], wall["data"] = sup["metrics"], sup["wall_s"], data_s
            sup_counts = sup["counts"]
        # The other part may have run, or finished, in another process while this one trained (and an
        # earlier run may have trained what this one found done): read their results only now.
        previous = out.card()
        if part == "supervisor":
            actor = _actor_on_disk(out)
        metrics = {"actor": {}, **previous.get("metrics", {}), **metrics}
        wall = {**previous.get("wall_time_s", {}), **wall}
        if sup_counts is None:
            sup_counts = {k: v for k, v in previous.get("data", {}).items() if k.startswith("supervisor_")}
        actor_done = actor["step"] >= actor_config.total_steps
        finished = actor_done and (supervisor_config is None or (out.supervisor_dir / VALIDATION_FILE).is_file())
        card = {"mode": mode, "recipe": to_plain(recipe), "from_sim": str(sim.root) if sim else "",
                "data": {"store": str(Path(store).resolve()), **split.summary(),
                         **({"replay_store": str(Path(replay).resolve())} if replay is not None else {}),
                         **({"wreck_store": str(Path(wrecks).resolve())} if wrecks is not None else {}),
                         **({"first_step_store": str(Path(first_steps).resolve())} if first_steps is not None
                            else {}),
                         "actor_train_samples": data.train_count, "actor_validation_samples": len(data.val_steps),
                         **sup_counts},
                "actor_config": to_plain(actor_config),
                "supervisor_config": to_plain(supervisor_config) if supervisor_config else None,
                "metrics": metrics, "wall_time_s": wall, "finished": finished,
                "actor_steps": {"start": actor["start"], "stop": actor["step"], "total": actor_config.total_steps}}
        if _rank() == 0:
            if finished:  # served as the sim checkpoint was, and as this folder's backend.yaml says if it exists
                settings = {**(sim.serving_settings() if sim else {}), **out.serving_settings()}
                out.write_backend(least_turn=actor_config.train.canonical_half_turn, settings=settings)
            out.write_card(card)
    return TrainingReport(out_dir=out.root, mode=mode, actor_start_step=actor["start"], actor_step=actor["step"],
                          actor_total_steps=actor_config.total_steps, finished=finished, card=card)


def _actor_on_disk(out: RacerCheckpoint) -> dict:
    """The actor's progress in `out` (every stage) without training it (--part supervisor)."""
    states = [load_train_state(out.actor_dir / key) for key in ("", *REFINER_KEYS)]
    step = sum(int(state["step"]) for state in states if state is not None)
    return {"start": step, "step": step, "wall_s": 0.0, "metrics": {}}


def _with_epochs(config: ActorConfig, recipe: Recipe, data: ActorData) -> ActorConfig:
    """Each stage's steps for `recipe.actor_epochs` passes over its own samples: stage one's
    (repeated and balanced), and the steps each second stage refines (it crops those only, once
    each: for the approach refiner a fifth of the steps)."""
    if recipe.actor_epochs <= 0:
        return config
    world = int(os.environ.get("WORLD_SIZE", "1"))

    def epochs(stage: ActorConfig, n_samples: int) -> ActorConfig:
        steps = max(1, math.ceil(recipe.actor_epochs * n_samples / (stage.train.batch_size * world)))
        train = dataclasses.replace(stage.train, steps=steps, warmup_steps=min(stage.train.warmup_steps, steps // 4))
        return dataclasses.replace(stage, train=train)

    refiners = {}
    for key, refiner in config.refiners().items():
        refined = stage_two_steps(data.train_steps, refiner)
        refiners[key] = epochs(refiner, len(repeat_store_steps(refined, refined, recipe.store_repeats)))
    return dataclasses.replace(epochs(config, data.train_count), **refiners)


def _seed_from_sim(sim_dir: Path, config: ActorConfig, actor_dir: Path) -> None:
    """Step 0 of a fine-tuning run's stage: the sim weights, a fresh optimizer and schedule for `config`."""
    _, model, sim_step = load_checkpoint(sim_dir)
    t = config.train
    torch.manual_seed(t.seed)
    optimizer = build_optimizer(t.optimizer, model.parameters(), t.lr, t.weight_decay)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, warmup_cosine(t.warmup_steps, t.steps, t.min_lr_ratio))
    save_checkpoint(actor_dir, model, config, 0, {"optimizer": optimizer.state_dict(),
                                                  "scheduler": scheduler.state_dict(), "rng": torch.get_rng_state()})
    logger.info("seeded %s with the sim actor of %s (step %d)", actor_dir, sim_dir, sim_step)


def _adopt_trained_stages(config: ActorConfig, actor_dir: Path) -> None:
    """An actor in `actor_dir` trained with exactly this config but for the second stages it has no
    folder of yet becomes this run's (its config now names this recipe's), so only those train: a
    copy of a trained actor's folder gets a second stage, or a new one once the old folder (e.g.
    `stage_two/`) is removed, without retraining the rest."""
    if not (actor_dir / CONFIG).is_file():
        return
    saved = load_config(actor_dir)
    untrained = {key: getattr(saved, key) for key in REFINER_KEYS if not (actor_dir / key / CONFIG).is_file()}
    if untrained and saved != config and saved == dataclasses.replace(config, **untrained):
        save_config(actor_dir, config)
        logger.info("%s holds this recipe's other stages: keeping them, training %s on top", actor_dir,
                    " and ".join(key for key in untrained if getattr(config, key) is not None))


def _train_actor(recipe: Recipe, config: ActorConfig, data: ActorData, out: RacerCheckpoint, sim, stop_after,
                 progress):
    """Stage one, then each second stage, on one step count (each stage's steps follow the last's)."""
    refiners = config.refiners()
    stages = [("", config), *refiners.items()]  # (folder inside the actor's, config)
    if refiners and _rank() == 0:
        _adopt_trained_stages(config, out.actor_dir)
    states = [load_train_state(out.actor_dir / key) for key, _ in stages]
    if sim is not None and _rank() == 0:
        for (key, stage_config), state in zip(stages, states):
            if state is None and (sim.actor_dir / key / CONFIG).is_file():
                _seed_from_sim(sim.actor_dir / key, stage_config, out.actor_dir / key)
    if int(os.environ.get("WORLD_SIZE", "1")) > 1 and torch.distributed.is_initialized():
        torch.distributed.barrier()
    stage_steps = [0 if state is None else int(state["step"]) for state in states]
    start = sum(stage_steps)
    total = config.total_steps
    end = total if stop_after is None else min(stop_after, total)
    history_path = out.actor_dir / VALIDATION_FILE
    history = json.loads(history_path.read_text()) if history_path.is_file() and start > 0 else []
    encoder = build_language_encoder(config.language_encoder, config.language_model_path, config.max_language_tokens)
    t0, losses, step, offset = time.perf_counter(), [], start, 0
    for index, (key, stage_config) in enumerate(stages):
        directory = out.actor_dir / key
        stage_end = min(stage_config.train.steps, end - offset)
        stops = sorted({b - offset for b in range(recipe.validate_every, end, recipe.validate_every)
                        if stage_steps[index] < b - offset < stage_end}
                       | ({stage_end} if stage_end > stage_steps[index] else set()))
        samples = data.train if index == 0 else None
        for stop in stops:
            if samples is None:  # built only when a second stage trains: a cloud per step at its finer voxel
                # (each step once, the store's own `store_repeats` times: repeating the far approaches
                # and balancing the tasks as stage one does measured worse at 3000 steps, docs/training.md)
                samples = stage_two_samples(data.train_steps, config, stage_config, recipe.store_repeats)
            result = train_actor(stage_config, samples, directory, language_encoder=encoder, resume=True,
                                 stop_after=stop, progress=progress)
            losses.extend(result.losses)
            step = offset + result.step
            if data.val_steps and _rank() == 0:
                device = next(result.model.parameters()).device
                if index == 0:
                    metrics = validate_actor(result.model, config, encoder, data.val, device)
                else:  # the actor as served so far: stage one's answer refined by the stages trained
                    metrics = validate_policy(_policy_so_far(config, out.actor_dir, key, result.model, encoder,
                                                             device), data.val_steps)
                history.append({"step": step, "stage": index + 1, **metrics})
                atomic_write_text(history_path, json.dumps(history, indent=1))
                logger.info("actor step %d (stage %d): translation error %.1f mm", step, index + 1,
                            1e3 * metrics["translation_error_m"])
        offset += stage_config.train.steps
    wall = time.perf_counter() - t0
    done = step - start
    metrics = {"final_train_loss": sum(losses[-20:]) / len(losses[-20:]) if losses else float("nan"),
               "steps_this_run": done, "s_per_step": wall / done if done else float("nan"),
               "validation_history": history}
    if history:
        metrics.update({f"val_{k}": v for k, v in history[-1].items() if k != "step"})
    return {"start": start, "step": step, "wall_s": wall, "metrics": metrics}


def _policy_so_far(config: ActorConfig, actor_dir: Path, key: str, model, encoder, device) -> ActorPolicy:
    """The actor of `config` as far as its second stage `key` (its `model` just trained): the stages
    after it left out, those before it loaded from `actor_dir`."""
    keys = list(config.refiners())
    kept = keys[:keys.index(key) + 1]
    partial = dataclasses.replace(config, **{k: None for k in keys if k not in kept})
    models = {k: load_checkpoint(actor_dir / k, device)[1] for k in kept if k != key} | {key: model}
    return ActorPolicy(partial, load_checkpoint(actor_dir, device)[1], encoder, device,
                       stage_two=models.get("stage_two"), stage_two_closed=models.get("stage_two_closed"))


def _train_supervisor(recipe: Recipe, config, split: Split, out: RacerCheckpoint, progress: bool,
                      wrecks: str | Path | None = None, first_steps: str | Path | None = None) -> dict:
    from racer_real.supervisor import Supervisor, train_supervisor

    t0 = time.perf_counter()
    train = supervisor_samples(split.train, recipe)
    if not train:
        raise DatasetError("no supervisor samples: the episodes carry no instructions of variant "
                           f"{recipe.instruction_field!r}; run `python -m racer_real.annotate` on the store")
    firsts = first_step_samples(first_steps, split, recipe) if first_steps is not None else []
    extra = wreck_samples(wrecks, split, recipe) if wrecks is not None else []
    train = repeat_help(train, recipe.supervisor_help_repeats) + firsts + extra * recipe.supervisor_wreck_repeats
    result = train_supervisor(config, train, out.supervisor_dir, resume=True, progress=progress, vision_extra=extra)
    val = spread(supervisor_samples(split.validation, recipe), recipe.supervisor_validation_samples)
    names = scene_object_names(split.validation)
    metrics = {"final_train_loss": sum(result.losses[-20:]) / len(result.losses[-20:]) if result.losses
               else float("nan"), "steps": result.steps, "resumed_from_step": result.resumed_from_step,
               "trainable_parameters": result.trainable_parameters, **result.vision_pretrain}
    if val:
        metrics.update(validate_supervisor(Supervisor.from_pretrained(out.supervisor_dir), val, names))
    atomic_write_text(out.supervisor_dir / VALIDATION_FILE, json.dumps(metrics, indent=1, default=str))
    return {"metrics": metrics, "wall_s": time.perf_counter() - t0,
            "counts": {"supervisor_train_samples": len(train), "supervisor_validation_samples": len(val),
                       **({"supervisor_wreck_samples": len(extra)} if wrecks is not None else {}),
                       **({"supervisor_first_step_samples": len(firsts)} if first_steps is not None else {})}}
