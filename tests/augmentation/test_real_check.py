"""Real episodes are checked and labelled, never rolled out."""

import dataclasses
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "annotation"))
from annotation_synth import fruit_episode  # noqa: E402

from racer_real import augment  # noqa: E402
from racer_real.dataset import EpisodeStore, TransitionType  # noqa: E402


def test_real_episodes_get_failure_reasons_and_checks(tmp_path):
    store = EpisodeStore(tmp_path / "real", create=True)
    episode = fruit_episode()
    steps = list(episode.steps)
    steps[1] = steps[1].replace(failure_reason="")  # the operator left it empty
    info = dataclasses.replace(episode.info, domain="real", parent_id=None)
    good = store.write(dataclasses.replace(episode, info=info, steps=tuple(steps)))
    steps[2] = steps[2].replace(transition_type=TransitionType.INTERMEDIATE)  # not followed by a recovery
    bad = store.write(dataclasses.replace(episode, info=info, steps=tuple(steps)))
    out = tmp_path / "aug.json"
    assert augment.main([str(store.root), "--json", str(out), "--no-progress"]) == 1
    result = json.loads(out.read_text())
    assert result["real_checked"] == 2 and result["sources"] == 0
    assert store.load(good).steps[1].failure_reason == "The gripper ended up a little too far right."
    assert store.load(good).info.meta["augment_check"]["ok"]
    [error] = result["errors"]
    assert error["episode"] == bad and "not a recovery" in error["problems"][0]
    assert augment.main([str(store.root), "--json", str(out), "--no-progress"]) == 1  # the bad one again
    result = json.loads(out.read_text())
    assert result["skipped_done"] == 1 and result["real_checked"] == 1
