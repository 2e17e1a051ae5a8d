"""The trained supervisor: image + goal + previous instruction + state description -> next instruction."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import torch

from racer_real.config import load_yaml_file
from racer_real.errors import ConfigError
from racer_real.language.prompt import (CATASTROPHIC_OPENING, FAILURE_OPENING, SupervisorOutput, build_prompt,
                                       parse_reply)
from racer_real.supervisor.config import SupervisorConfig
from racer_real.supervisor.encoding import encode_prompt
from racer_real.supervisor.model import SupervisorModel, load_pretrained
from racer_real.supervisor.train import CONFIG_FILE

logger = logging.getLogger(__name__)


class Supervisor:
    """Writes the next instruction with greedy `generate()` (deterministic for a given input).

    `help_bias` > 0 makes it readier to ask for help: added to the logit of the token where the
    catastrophic opening ("The robot failed and the scene is beyond recovery.") parts from the
    failure opening, when the reply has got that far (`generate`'s `sequence_bias`). The
    decision threshold of a help classifier, in logits: calibrate it on episodes neither trained
    nor tested on (`python -m racer_real.training.heldout --split all --help-bias B`).
    """

    def __init__(self, model: SupervisorModel, config: SupervisorConfig, help_bias: float = 0.0):
        self._model = model
        self.config = config
        self._model.model.eval()
        self.help_bias = help_bias
        self._sequence_bias = {help_branch_tokens(model.tokenizer): help_bias} if help_bias else None

    @classmethod
    def from_pretrained(cls, directory: str | os.PathLike, help_bias: float = 0.0) -> "Supervisor":
        """Load what `train_supervisor` saved (a merged model, or an adapter on `pretrained_dir`)."""
        directory = Path(directory)
        config_path = directory / CONFIG_FILE
        if not config_path.is_file():
            raise ConfigError(f"{directory} holds no {CONFIG_FILE}: pass a directory written by train_supervisor")
        config = load_yaml_file(SupervisorConfig, config_path)
        if (directory / "adapter").is_dir():
            from peft import PeftModel

            base = load_pretrained(config.pretrained_dir, config.architecture, config.torch_dtype)
            model = SupervisorModel(model=PeftModel.from_pretrained(base.model, directory / "adapter"),
                                    processor=base.processor)
        else:
            model = load_pretrained(directory, config.architecture, config.torch_dtype)
        return cls(model, config, help_bias)

    @property
    def model(self) -> SupervisorModel:
        return self._model

    @torch.inference_mode()
    def generate_reply(self, image: np.ndarray, prompt: str, max_new_tokens: int | None = None,
                       previous_image: np.ndarray | None = None) -> str:
        """The raw reply text for a full prompt (`previous_image`: the step before's front image, read by a
        tower with a `tiny.image_input` other than "current"; None stands for a first step: no change)."""
        enc = encode_prompt(self._model.processor, image, prompt, self.config.system_prompt, previous_image,
                            self._model.image_input)
        device = next(self._model.model.parameters()).device
        enc = {k: v.to(device) for k, v in enc.items()}
        out = self._model.model.generate(**enc, max_new_tokens=max_new_tokens or self.config.train.max_new_tokens,
                                         do_sample=False, sequence_bias=self._sequence_bias)
        new_tokens = out[0, enc["input_ids"].shape[1]:]
        return self._model.tokenizer.decode(new_tokens, skip_special_tokens=True).strip()

    def next_instruction(self, image: np.ndarray, goal: str, prev_instruction: str | None,
                         state_description: str = "", previous_image: np.ndarray | None = None) -> SupervisorOutput:
        """`prev_instruction` None means the first step of an episode."""
        reply = self.generate_reply(image, build_prompt(goal, prev_instruction, state_description),
                                    previous_image=previous_image)
        output = parse_reply(reply)
        if not output.well_formed:
            logger.warning("supervisor reply is not in the expected form: %r", reply[:200])
        return output


def help_branch_tokens(tokenizer) -> tuple[int, ...]:
    """The reply's tokens up to and including the first where the catastrophic opening differs
    from the failure opening (tokenized as training appends a target: after a space)."""
    help_ids = tokenizer(" " + CATASTROPHIC_OPENING, add_special_tokens=False)["input_ids"]
    failure_ids = tokenizer(" " + FAILURE_OPENING, add_special_tokens=False)["input_ids"]
    split = next(i for i, (a, b) in enumerate(zip(help_ids, failure_ids)) if a != b)
    return tuple(help_ids[:split + 1])
