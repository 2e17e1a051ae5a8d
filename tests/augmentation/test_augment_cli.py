"""`python -m racer_real.augment` end to end on a recorded demo: episodes written, valid, resumable."""

import json

import pytest

from racer_real import augment
from racer_real.dataset import EpisodeStore, validate_episode


@pytest.mark.slow
def test_augment_store_is_parallel_valid_and_resumable(fruit_demo, tmp_path):
    source, demo = fruit_demo
    out_store, out = tmp_path / "aug", tmp_path / "aug.json"
    args = [str(source.root), "--out", str(out_store), "--candidates", "1", "--keep", "1", "--workers", "2",
            "--json", str(out), "--no-progress"]
    assert augment.main(args) == 0
    result = json.loads(out.read_text())
    [summary] = result["summaries"]
    assert summary["tried"] == 4 and result["by_task"]["pick_and_place_fruit"]["tried"] == 4
    store = EpisodeStore(out_store)
    assert len(store) == len(summary["written"]) == summary["kept"] + summary["catastrophic"]
    for episode in store:
        assert episode.info.parent_id == demo.episode_id
        assert validate_episode(store, episode.episode_id) == []
        assert episode.info.meta["augmentation"]["outcome"] in ("success", "catastrophic")
    assert augment.main(args) == 0  # a rerun finds the source done and writes nothing
    assert json.loads(out.read_text())["skipped_done"] == 1 and len(store) == len(summary["written"])
