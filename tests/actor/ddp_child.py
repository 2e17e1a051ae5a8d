"""Run by test_train under torchrun: two ranks train two steps with the unchanged train_actor."""

import dataclasses
import os
import sys

from safetensors.torch import save_file

from actor_synth import scene_samples
from racer_real.actor import actor_preset, train_actor

out = sys.argv[1]
tiny = actor_preset("tiny")
config = dataclasses.replace(tiny, image_size_px=32, width=64, per_view_layers=1, joint_layers=1, decoder_channels=8,
                             train=dataclasses.replace(tiny.train, steps=2, batch_size=2, warmup_steps=1))
result = train_actor(config, scene_samples(8), out, progress=False, resume=False)
if os.environ["RANK"] == "1":  # rank 0 wrote the checkpoint; rank 1 shows its replica for comparison
    save_file({k: v.detach().contiguous() for k, v in result.model.state_dict().items()},
              os.path.join(out, "rank1.safetensors"))
