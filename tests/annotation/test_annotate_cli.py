"""`python -m racer_real.annotate` on a store: scene files for real episodes, resume, richness JSON."""

import dataclasses
import json

from annotation_synth import fruit_episode

from racer_real import annotate
from racer_real.annotation.scene_file import SCENE_FILE, load_scene_objects
from racer_real.dataset import EpisodeStore
from racer_real.dataset.stats import LANGUAGE_FIELDS


def test_annotate_store(tmp_path, capsys):
    store = EpisodeStore(tmp_path / "store", create=True)
    sim = store.write(fruit_episode())
    real_episode = fruit_episode()
    real = store.write(dataclasses.replace(real_episode, info=dataclasses.replace(
        real_episode.info, domain="real", scene_objects=())))
    out = tmp_path / "a.json"
    assert annotate.main([str(store.root), "--json", str(out)]) == 1  # the real episode has no scene objects
    result = json.loads(out.read_text())
    assert SCENE_FILE in result["problems"][real] and result["annotated"] == 1

    (store.root / real / SCENE_FILE).write_text(
        "objects:\n"
        "  - {name: apple, colour: green, shape: sphere, position: [0.45, 0.0, 0.03]}\n"
        "  - {name: blue bowl, colour: blue, shape: container, position: [0.56, -0.23, 0.0]}\n")
    assert len(load_scene_objects(store.root / real / SCENE_FILE)) == 2
    assert annotate.main([str(store.root), "--json", str(out), "--seed", "1"]) == 0
    result = json.loads(out.read_text())
    assert result["annotated"] == 1 and result["skipped"] == 1
    assert result["richness"]["rich"]["mean_words"] > 2 * result["richness"]["simple"]["mean_words"]
    for episode_id in (sim, real):
        for step in store.load(episode_id).steps:
            assert all(getattr(step.instructions, f) for f in LANGUAGE_FIELDS)
    real_rich = " ".join(s.instructions.rich for s in store.load(real).steps)
    assert "lemon" not in real_rich  # the scene file, not the stored objects, is what gets named
    capsys.readouterr()
    assert annotate.main([str(store.root), "--json", str(out), "--no-progress"]) == 0
    assert json.loads(out.read_text())["skipped"] == 2 and "annotate (template)" not in capsys.readouterr().err
