"""`python -m racer_real.dataset validate|stats|show` on a small real store."""

import json
import subprocess
import sys

import numpy as np
from PIL import Image

import dataset_synth
from racer_real.dataset import Episode, EpisodeStore, Instructions
from racer_real.dataset.__main__ import main


def _store(tmp_path):
    store = EpisodeStore(tmp_path / "store", create=True)
    rng = np.random.default_rng(0)
    for task, n in (("open_drawer", 3), ("push_buttons", 2)):
        for _ in range(n):
            store.write(Episode(info=dataset_synth.info(task), steps=dataset_synth.steps(rng, 5)))
    return store


def test_stats_counts_and_language(tmp_path):
    store = _store(tmp_path)
    out = tmp_path / "stats.json"
    assert main(["stats", str(store.root), "--json", str(out)]) == 0
    stats = json.loads(out.read_text())
    assert stats["ok"] and stats["episodes"] == 5 and stats["steps"] == 25
    assert stats["by_task"] == {"open_drawer": 3, "push_buttons": 2}
    assert stats["by_transition_type"] == {"expert": 5, "perturbation": 5, "intermediate": 5, "recovery": 5,
                                           "catastrophic": 5}
    assert "language" not in stats  # nothing annotated yet

    store.update_annotations("episode_000000", {0: Instructions(simple="open the drawer",
                                                                rich="Move down a little to grasp the red handle."),
                                                1: Instructions(simple="move left")})
    assert main(["stats", str(store.root), "--json", str(out)]) == 0
    language = json.loads(out.read_text())["language"]
    assert language["simple"]["mean_words"] == 2.5 and language["simple"]["unique_words"] == 5
    assert language["rich"]["mean_words"] == 9 and language["rich"]["annotated_steps"] == 1


def test_validate_exit_status_names_the_episode(tmp_path, capsys):
    store = _store(tmp_path)
    assert main(["validate", str(store.root)]) == 0
    (store.root / "episode_000003" / "0002_rgb.png").unlink()
    report = tmp_path / "v.json"
    assert main(["validate", str(store.root), "--json", str(report)]) == 1
    printed = capsys.readouterr().out
    assert "INVALID episode_000003: step 2" in printed and "0002_rgb.png" in printed
    result = json.loads(report.read_text())
    assert not result["ok"] and list(result["invalid"]) == ["episode_000003"] and result["valid"] == 4
    # the module entry point itself, as a user runs it
    run = subprocess.run([sys.executable, "-m", "racer_real.dataset", "validate", str(store.root)],
                         capture_output=True, text=True)
    assert run.returncode == 1 and "episode_000003" in run.stdout


def test_show_renders_a_contact_sheet(tmp_path):
    store = _store(tmp_path)
    store.update_annotations("episode_000001", {1: Instructions(rich="Lift the gripper up significantly.")})
    out = tmp_path / "sheet.png"
    assert main(["show", str(store.root), "1", "--out", str(out), "--columns", "3"]) == 0
    sheet = np.asarray(Image.open(out).convert("RGB"))
    assert sheet.shape[1] == 3 * (320 + 8) and sheet.shape[0] > 2 * 213
    red = np.all(sheet == (220, 50, 47), axis=-1)  # the perturbation step's border
    assert red.any()
    assert main(["show", str(store.root), "episode_000042", "--out", str(out)]) == 1  # unknown episode


def test_merge_copies_episodes_as_they_are_and_only_once(tmp_path):
    source = _store(tmp_path)
    target = EpisodeStore(tmp_path / "target", create=True)
    rng = np.random.default_rng(1)
    target.write(Episode(info=dataset_synth.info("open_drawer", parent_id="episode_000007"),
                         steps=dataset_synth.steps(rng, 3)))
    out = tmp_path / "merge.json"
    assert main(["merge", str(source.root), "--into", str(target.root), "--json", str(out)]) == 0
    assert json.loads(out.read_text())["merged"] == 5 and len(target) == 6
    for i, copy_id in zip(source.episode_ids(), target.episode_ids()[1:]):
        original, copy = source.load(i), target.load(copy_id)
        assert copy.info.task == original.info.task and copy.info.parent_id == original.info.parent_id
        assert copy.info.meta["merged_from"].endswith(f"::{i}")
        for a, b in zip(original.steps, copy.steps):
            assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth_m, b.depth_m)
            assert a.transition_type == b.transition_type and np.array_equal(a.X_BaseEE, b.X_BaseEE)
    # a re-run (e.g. after an interruption) copies only what is not there yet
    source.write(Episode(info=dataset_synth.info("push_buttons"), steps=dataset_synth.steps(rng, 2)))
    assert main(["merge", str(source.root), "--into", str(target.root), "--json", str(out)]) == 0
    assert json.loads(out.read_text())["merged"] == 1 and len(target) == 7
    assert not target.tmp_dirs()
    assert main(["merge", str(source.root), "--into", str(source.root)]) == 1  # into itself: refused
