"""The README's main job, end to end at CI size: a tiny sim checkpoint trained here, then the
quickstart records real-domain demos, annotates, fine-tunes, serves and runs the closed loop."""

import json
from pathlib import Path

import yaml

from racer_real import annotate, quickstart, record_demo, train

from ci_sizes import CI_SUPERVISOR, ci_actor

TRAINING_DIR = Path(__file__).resolve().parents[2] / "training"
CI_ACTOR = ci_actor(steps=4)


def ci_recipe(folder: Path, base: str) -> Path:
    """The shipped recipe `base` with CI-size models and steps."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("actor_tiny.yaml", "supervisor_tiny.yaml"):
        (folder / name).write_text((TRAINING_DIR / name).read_text())
    data = yaml.safe_load((TRAINING_DIR / base).read_text())
    data.update(actor_overrides=CI_ACTOR, supervisor_overrides=CI_SUPERVISOR, validate_every=2, validation_samples=2,
                supervisor_validation_samples=1, supervisor_image_px=32, actor_epochs=1)
    data.pop("scratch_overrides", None)
    path = folder / base
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_main_job_at_ci_size(tmp_path):
    sim_store, sim_ckpt = tmp_path / "sim_demos", tmp_path / "racer_sim"
    task = "pick_and_place_fruit"
    assert record_demo.main(["--sim", "--task", task, "--demos", "1", "--perturbations", "0",
                             "--out", str(sim_store)]) == 0
    assert annotate.main([str(sim_store)]) == 0
    assert train.main([str(sim_store), "--out", str(sim_ckpt), "--recipe",
                       str(ci_recipe(tmp_path / "recipes", "racer_tiny.yaml")), "--no-progress"]) == 0
    out, result_json = tmp_path / "quickstart", tmp_path / "quickstart.json"
    code = quickstart.main(["--from-sim", str(sim_ckpt), "--task", task, "--demos", "1", "--perturbations", "0",
                            "--episodes", "1", "--recipe", str(ci_recipe(tmp_path / "recipes", "finetune_quickstart.yaml")),
                            "--out", str(out), "--json", str(result_json)])
    result = json.loads(result_json.read_text())
    assert code == 0, result
    assert result["tasks"][task]["episodes"] == 1  # success is not asserted: a 4-step model
    assert (out / "finetuned" / "backend.yaml").is_file() and (out / "eval" / "results.md").is_file()
    demo = json.loads(next((out / "real_demos").glob("episode_*/episode.json")).read_text())
    assert demo["episode"]["domain"] == "real"
