"""Round trip, numbering, atomic updates and schema-version checks of the episode store."""

import json
import os

import numpy as np
import pytest

import dataset_synth
from racer_real.contracts import SceneBounds, pose_matrix
from racer_real.dataset import (Episode, EpisodeStore, ImageSource, Instructions, Step, TransitionType,
                                validate_episode)
from racer_real.dataset.store import _rename_noreplace
from racer_real.errors import DatasetError


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(0)
    store = EpisodeStore(tmp_path / "store", create=True)
    steps = dataset_synth.steps(rng, 5)
    info = dataset_synth.info(parent_id="episode_000003")
    episode_id = store.write(Episode(info=info, steps=steps))
    assert episode_id == "episode_000000"

    loaded = EpisodeStore(tmp_path / "store").load(episode_id)
    assert loaded.info == info and loaded.episode_id == episode_id
    assert len(loaded.steps) == len(steps)
    for a, b in zip(steps, loaded.steps):
        assert np.array_equal(a.rgb, b.rgb) and b.rgb.dtype == np.uint8
        valid = a.depth_m > 0
        assert np.array_equal(valid, b.depth_m > 0)
        assert np.abs(a.depth_m[valid] - b.depth_m[valid]).max() <= 0.001  # stored in millimetres
        assert b.depth_m.dtype == np.float32
        for name in ("X_BaseCamera", "X_BaseEE", "joint_positions"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert (a.gripper_width_m, a.gripper_open, a.timestamp_s) == (b.gripper_width_m, b.gripper_open, b.timestamp_s)
        assert a.intrinsics == b.intrinsics
        assert (a.transition_type, a.failure_reason, a.meta) == (b.transition_type, b.failure_reason, b.meta)
        if a.action is None:
            assert b.action is None
        else:
            assert np.array_equal(a.action.to_array(), b.action.to_array())
    assert loaded.steps[-1].action is None
    obs = loaded.steps[0].observation
    assert obs.calibration_ref == "sim:ground_truth" and obs.rgb.shape == (64, 96, 3)


def test_numbering_continues_and_nothing_is_overwritten(tmp_path):
    rng = np.random.default_rng(1)
    store = EpisodeStore(tmp_path, create=True)
    first, second = store.writer(dataset_synth.info()), store.writer(dataset_synth.info())
    for w in (first, second):
        for step in dataset_synth.steps(rng, 2):
            w.add_step(step)
    assert store.episode_ids() == []  # in progress: not listed
    assert len(store.tmp_dirs()) == 2
    assert first.commit() == "episode_000000"
    assert second.commit() == "episode_000001"
    before = (tmp_path / "episode_000000" / "episode.json").read_bytes()
    with pytest.raises(FileExistsError):
        _rename_noreplace(tmp_path / "episode_000001", tmp_path / "episode_000000")
    assert (tmp_path / "episode_000000" / "episode.json").read_bytes() == before

    os.rename(tmp_path / "episode_000001", tmp_path / "episode_000007")  # a gap: numbering goes on after the highest
    assert EpisodeStore(tmp_path).write(Episode(info=dataset_synth.info(), steps=dataset_synth.steps(rng, 2))) \
        == "episode_000008"


def test_abandoned_writer_leaves_nothing(tmp_path):
    store = EpisodeStore(tmp_path, create=True)
    with pytest.raises(RuntimeError):
        with store.writer(dataset_synth.info()) as w:
            w.add_step(dataset_synth.steps(np.random.default_rng(2), 2)[0])
            raise RuntimeError("operator pressed discard")
    assert store.episode_ids() == [] and store.tmp_dirs() == []


def test_bad_steps_are_refused_before_writing(tmp_path):
    store = EpisodeStore(tmp_path, create=True)
    rng = np.random.default_rng(3)
    with store.writer(dataset_synth.info()) as w:
        with pytest.raises(DatasetError, match="at least one step"):
            w.commit()
        final = dataset_synth.steps(rng, 1)[0]
        w.add_step(final)
        with pytest.raises(DatasetError, match="only the final step"):
            w.add_step(final)
    bad = dataset_synth.steps(rng, 2)[0].replace(X_BaseEE=np.full((4, 4), np.nan))
    with store.writer(dataset_synth.info()) as w:
        with pytest.raises(DatasetError, match="non-finite"):
            w.add_step(bad)
        assert w.num_steps == 0


def test_newer_schema_versions_are_refused(tmp_path):
    store = EpisodeStore(tmp_path, create=True)
    episode_id = store.write(Episode(info=dataset_synth.info(), steps=dataset_synth.steps(np.random.default_rng(4), 2)))
    path = tmp_path / episode_id / "episode.json"
    document = json.loads(path.read_text())
    document["schema_version"] = 99
    path.write_text(json.dumps(document))
    with pytest.raises(DatasetError, match="schema version 99.*upgrade racer_real"):
        store.load(episode_id)
    assert "upgrade racer_real" in validate_episode(store, episode_id)[0]

    (tmp_path / "store.json").write_text(json.dumps({"format": "racer_real.episode_store", "schema_version": 5}))
    with pytest.raises(DatasetError, match="schema version 5.*upgrade racer_real"):
        EpisodeStore(tmp_path)


def test_not_a_store(tmp_path):
    with pytest.raises(DatasetError, match="not an episode store"):
        EpisodeStore(tmp_path / "missing")
    (tmp_path / "other.txt").write_text("x")
    with pytest.raises(DatasetError, match="holds other files"):
        EpisodeStore(tmp_path, create=True)


def test_annotation_update_is_atomic_and_kept(tmp_path):
    store = EpisodeStore(tmp_path, create=True)
    episode_id = store.write(Episode(info=dataset_synth.info(), steps=dataset_synth.steps(np.random.default_rng(5), 3)))
    labels = Instructions(heuristic="move down a little", simple="lower the gripper",
                          rich="The gripper is above the apple; lower it to grasp.",
                          rich_no_failure_analysis="Lower it to grasp.")
    store.update_annotations(episode_id, {1: labels}, failure_reasons={2: "slipped"}, episode_meta={"annotator": "t"})
    episode = store.load(episode_id)
    assert episode.steps[1].instructions == labels and episode.steps[0].instructions == Instructions()
    assert episode.steps[2].failure_reason == "slipped"
    assert episode.info.meta == {"operator": "test", "annotator": "t"}
    assert not [p for p in (tmp_path / episode_id).iterdir() if p.name.startswith(".")]  # no temp file left
    with pytest.raises(DatasetError, match="no step 9"):
        store.update_annotations(episode_id, {9: labels})
    with pytest.raises(DatasetError, match="did you mean"):
        store.resolve("episode_00000")


def test_validate_names_the_problem(tmp_path):
    store = EpisodeStore(tmp_path, create=True)
    rng = np.random.default_rng(6)
    good = store.write(Episode(info=dataset_synth.info(), steps=dataset_synth.steps(rng, 2)))
    bad = store.write(Episode(info=dataset_synth.info(), steps=dataset_synth.steps(rng, 2)))
    (tmp_path / bad / "0001_depth.png").write_bytes(b"\x89PNG truncated")
    assert validate_episode(store, good) == []
    problems = validate_episode(store, bad)
    assert len(problems) == 1 and "step 1" in problems[0] and "0001_depth.png" in problems[0]
    document = json.loads((tmp_path / good / "episode.json").read_text())
    document["steps"][0]["transition_type"] = "oops"
    (tmp_path / good / "episode.json").write_text(json.dumps(document))
    assert "oops" in validate_episode(store, good)[0]


def test_point_cloud_in_base_frame():
    k = dataset_synth.INTRINSICS
    depth = np.full((k.height_px, k.width_px), 1.0, np.float32)
    depth[0, :] = 0.0  # invalid row is dropped
    rgb = np.zeros((k.height_px, k.width_px, 3), np.uint8)
    rgb[..., 0] = 255
    X_BaseCamera = pose_matrix(np.array([1.0, 0.0, 0.5]), np.array([0.0, 0.0, 0.0, 1.0]))
    step = Step(images=ImageSource.from_arrays(rgb, depth), intrinsics=k, X_BaseCamera=X_BaseCamera,
                joint_positions=np.zeros(7), X_BaseEE=np.eye(4), gripper_width_m=0.08, gripper_open=True,
                timestamp_s=0.0, transition_type=TransitionType.EXPERT)
    cloud = step.point_cloud()
    points = np.asarray(cloud.points)
    assert points.shape == ((k.height_px - 1) * k.width_px, 3)
    assert np.allclose(points[:, 2], 1.5) and np.allclose(np.asarray(cloud.colors), [1, 0, 0])
    centre = points[np.argmin(np.linalg.norm(points[:, :2] - [1.0, 0.0], axis=1))]
    assert np.allclose(centre[:2], [1.0, 0.0], atol=1.0 / k.fx)  # the principal ray lands at the camera's x, y
    cropped = np.asarray(step.point_cloud(SceneBounds(lower=(0.9, -0.1, 1.0), upper=(1.1, 0.1, 2.0))).points)
    assert 0 < len(cropped) < len(points) and np.all(np.abs(cropped[:, 0] - 1.0) <= 0.1)


def test_released_images_are_read_again_from_the_store(tmp_path):
    rng = np.random.default_rng(4)
    store = EpisodeStore(tmp_path, create=True)
    episode = store.load(store.write(Episode(info=dataset_synth.info(), steps=dataset_synth.steps(rng, 2))))
    step = episode.steps[0]
    rgb, depth = step.rgb.copy(), step.depth_m.copy()
    assert "arrays" in vars(step.images)  # decoded once, then kept ...
    step.images.release()
    assert "arrays" not in vars(step.images)  # ... until released: the arrays are gone from memory
    assert np.array_equal(step.rgb, rgb) and np.array_equal(step.depth_m, depth)  # and decoded again on use
