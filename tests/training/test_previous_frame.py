"""A supervisor whose tower reads the change from the step before, trained by `train` and served: the
server keeps each session's last frame and shows it with the next."""

import torch

from racer_real import train as train_cmd
from racer_real.serving.backend import load_backend
from racer_real.serving.protocol import StepRequest
from racer_real.supervisor.vision_pretrain import vision_tower

from training_support import CI_SUPERVISOR, episode, write_recipe


def _request(i: int, session: str, prev_instruction: str, observation) -> StepRequest:
    return StepRequest(request_id=f"r{i}", session=session, deadline_s=1e12, goal="grasp the red cube",
                       prev_instruction=prev_instruction, operator_instruction=None, observation=observation)


def test_the_server_shows_the_sessions_last_frame(store, tmp_path):
    change = {**CI_SUPERVISOR, "tiny": {**CI_SUPERVISOR["tiny"], "image_input": "change"}}
    recipe = write_recipe(tmp_path / "recipes", "change", supervisor_overrides=change)
    out = tmp_path / "run"
    assert train_cmd.main([str(store), "--out", str(out), "--recipe", str(recipe), "--no-progress"]) == 0
    backend = load_backend(out)
    supervisor = backend.supervisor
    model = supervisor.model
    assert model.image_input == "change"
    seen = []  # the pixels the tower is given, caught at its input
    vision_tower(model.model).register_forward_pre_hook(lambda _, args: seen.append(args[0].clone()))
    before, now = episode(0, "touch_cube").steps[0].observation, episode(3, "grasp_cube").steps[2].observation
    first = backend.step(_request(0, "s", "", before))
    backend.step(_request(1, "s", first.instruction, now))
    assert seen and not seen[0].any()  # a first step: no change
    assert seen[-1].any() and torch.equal(seen[-1], model.tower_pixels([now.rgb], [before.rgb]))  # from before
    backend.step(_request(2, "other", "Move up.", now))  # a session the server has not seen: no frame before
    assert not seen[-1].any()
