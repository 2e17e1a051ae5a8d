"""CI-size model overrides shared by the training and pipeline tests (tests/ is on pytest's pythonpath)."""


def ci_actor(steps: int) -> dict:
    return {"image_size_px": 32, "patch_size_px": 8, "width": 32, "heads": 2, "per_view_layers": 1,
            "joint_layers": 1, "decoder_channels": 8, "max_points": 800,
            "train": {"steps": steps, "batch_size": 2, "warmup_steps": 1, "checkpoint_every": 1000}}


CI_SUPERVISOR = {"tiny": {"image_size": 32, "patch_size": 16, "vision_hidden": 32, "vision_layers": 1,
                          "vision_heads": 2, "text_hidden": 64, "text_layers": 1, "text_heads": 2,
                          "text_intermediate": 128, "vocab_size": 320, "max_positions": 384},
                 "train": {"epochs": 1, "batch_size": 4, "max_new_tokens": 24, "checkpoint_every": 1000}}
