import json
from pathlib import Path

import pytest

from racer_real.errors import ConfigError
from racer_real.evaluate import build_parser, main
from racer_real.evaluation.protocol import EvalConfig, plan_episodes
from racer_real.evaluation.report import markdown_table, summarise


def test_protocol_has_the_papers_goal_change_share_and_shared_seeds():
    specs = plan_episodes(EvalConfig(tasks=("open_drawer", "push_buttons"), episodes=10, seed_groups=(0, 1)),
                          ["RACER", "RVT"])
    assert len(specs) == 2 * 2 * 2 * 10
    racer = [s for s in specs if s.variant == "RACER" and s.task == "open_drawer" and s.seed_group == 0]
    assert sum(s.goal_change for s in racer) == 3  # 7 regular + 3 goal change, as the paper
    rvt = [s for s in specs if s.variant == "RVT" and s.task == "open_drawer" and s.seed_group == 0]
    assert [s.seed for s in racer] == [s.seed for s in rvt]  # every variant meets the same episodes
    assert [s.scene_key for s in racer] == [s.scene_key for s in rvt] and racer[0].key != rvt[0].key


def test_every_domain_preset_is_an_evaluation_domain_and_others_are_named_errors():
    for domain in ("sim", "real", "real_appearance", "real_geometry"):
        assert EvalConfig(tasks=("open_drawer",), domain=domain).domain == domain
        assert build_parser().parse_args(["--checkpoint", "x", "--domain", domain]).domain == domain
    with pytest.raises(ConfigError, match="real_appearance"):
        EvalConfig(tasks=("open_drawer",), domain="reel")


def test_ci_sized_evaluation_through_server_and_loop_then_resume(tmp_path):
    """One episode per task with the scripted expert served over ZMQ, a goal change in one of them."""
    checkpoint = tmp_path / "expert"
    checkpoint.mkdir()
    (checkpoint / "backend.yaml").write_text("kind: scripted_expert\n")
    out, result_json = tmp_path / "eval", tmp_path / "eval.json"
    argv = ["--checkpoint", f"EXPERT={checkpoint}", "--task", "all", "--episodes", "1", "--goal-change-fraction",
            "0", "--out", str(out), "--json", str(result_json), "--videos", "1", "--workers", "1"]
    code = main(argv)
    result = json.loads(result_json.read_text())
    assert code == 0, result
    assert set(result["tasks"]) == {"open_drawer", "pick_and_place_fruit", "push_buttons", "put_item_on_shelf"}
    assert all(t["episodes"] == 1 for t in result["tasks"].values())
    assert sum(t["successes"] for t in result["tasks"].values()) >= 3  # the expert, through the real loop
    records = [json.loads(l) for l in (out / "episodes.jsonl").read_text().splitlines()]
    assert all("catastrophe" in r and r["catastrophe"] is None for r in records)  # the expert ruins no scene
    assert all(isinstance(r["end_gripper_open"], bool) for r in records)
    assert "| EXPERT |" in (out / "results.md").read_text()
    assert (out / "results.png").stat().st_size > 5_000 and result["videos"]
    # A rerun finds every episode done and recomputes the same table.
    lines_before = (out / "episodes.jsonl").read_text().count("\n")
    assert main(argv) == 0
    assert (out / "episodes.jsonl").read_text().count("\n") == lines_before
    # An episode that crashed (here: its record rewritten as an error) is run again on resume.
    records = [json.loads(l) for l in (out / "episodes.jsonl").read_text().splitlines()]
    crashed = {**records[0], "error": "FileExistsError: simulated", "success": False}
    with open(out / "episodes.jsonl", "a") as f:
        f.write(json.dumps(crashed) + "\n")
    assert main(argv) == 0
    final = [json.loads(l) for l in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(final) == lines_before + 2 and not final[-1].get("error") and final[-1]["key"] == crashed["key"]
    assert json.loads(result_json.read_text())["errors"] == 0


def test_two_checkpoints_are_told_each_move_in_the_same_words(tmp_path):
    # The oracle's wording was seeded by the episode id, which names the checkpoint: the same weights
    # evaluated under two names heard every move in other words (61.2% against 52.5%).
    checkpoint = tmp_path / "expert"
    checkpoint.mkdir()
    (checkpoint / "backend.yaml").write_text("kind: scripted_expert\n")
    out = tmp_path / "eval"
    argv = ["--checkpoint", f"ONE={checkpoint}", "--checkpoint", f"TWO={checkpoint}", "--task", "open_drawer",
            "--episodes", "1", "--goal-change-fraction", "0", "--instructions", "oracle", "--out", str(out),
            "--workers", "1"]
    assert main(argv) == 0
    assert main([*argv[:2], *argv[4:], "--seed", "1"]) == 0  # ONE again, other words: its own episode key
    told = {}
    for record in map(json.loads, (out / "episodes.jsonl").read_text().splitlines()):
        events = map(json.loads, (Path(record["log_folder"]) / "events.jsonl").read_text().splitlines())
        told[record["key"]] = [e["instruction"] for e in events if e["type"] == "step"]
    one, two, reworded = (told[f"{variant}|sim|oracle{wording}|open_drawer|0|0"]
                          for variant, wording in (("ONE", ""), ("TWO", ""), ("ONE", "~w1")))
    assert len(told) == 3 and len(one) >= 2 and one == two and one != reworded, told


def test_a_server_that_cannot_start_says_why_and_where_its_log_is(tmp_path):
    from racer_real.errors import RacerError
    from racer_real.evaluate import start_server

    (tmp_path / "ckpt").mkdir()
    (tmp_path / "ckpt" / "backend.yaml").write_text("kind: nonsense\n")
    said = r"exited with 2 .*unknown backend kind 'nonsense'.*\n\(its log: .*serve\.log\)"
    with pytest.raises(RacerError, match=said):
        start_server(tmp_path / "ckpt", tmp_path / "logs" / "serve.log")


def test_the_table_says_how_often_the_told_keyframe_is_reached_first_try_and_after_a_miss():
    def record(variant, index, success, reach):
        return {"variant": variant, "task": "open_drawer", "seed_group": 0, "index": index, "goal_change": False,
                "success": success, "motions": 5, "interventions": 0, "reach": reach}
    records = [record("ORACLE", 0, True, {"first_tries": 3, "first_reached": 3, "retries": 0, "retry_reached": 0}),
               record("ORACLE", 1, False, {"first_tries": 1, "first_reached": 0, "retries": 10, "retry_reached": 1,
                                           "replans": 2}),
               record("SUPERVISOR", 0, False, None)]  # no instructor: nothing judged (and older records)
    summary = summarise(records)
    assert summary["ORACLE"]["average"]["first_try_reach_rate"] == 75.0
    assert summary["ORACLE"]["average"]["retry_reach_rate"] == 10.0
    assert summary["SUPERVISOR"]["average"]["retry_reach_rate"] is None
    assert summary["ORACLE"]["average"]["replans"] == 2 and summary["SUPERVISOR"]["average"]["replans"] == 0
    table = markdown_table(summary, ("open_drawer",))
    assert "keyframe reached: first try / after a miss" in table
    assert "| 75% / 10% |" in table and "| – / – |" in table
    assert "failed with the gripper" not in table  # records without the arm's end state: no column


def test_the_table_counts_failures_by_the_gripper_they_ended_with():
    def record(index, success, end_open):
        return {"variant": "RACER", "task": "pick_and_place_fruit", "seed_group": 0, "index": index,
                "goal_change": False, "success": success, "motions": 5, "interventions": 0, "reach": None,
                "end_gripper_open": end_open}
    records = [record(0, True, True), record(1, False, True), record(2, False, False), record(3, False, False)]
    summary = summarise(records)
    assert summary["RACER"]["average"]["failed_gripper"] == {"open": 1, "closed": 2}  # the success is not counted
    table = markdown_table(summary, ("pick_and_place_fruit",))
    assert "failed with the gripper open / closed |" in table and table.splitlines()[2].endswith("| 1 / 2 |")


def test_calls_for_help_are_scored_against_the_twins_ground_truth():
    def record(index, outcome, catastrophe):
        return {"variant": "RACER", "task": "put_item_on_shelf", "seed_group": 0, "index": index,
                "goal_change": False, "success": outcome == "success", "outcome": outcome, "motions": 4,
                "interventions": 0, "reach": None, "catastrophe": catastrophe}
    knocked = {"body": "soup_can", "kind": "knocked_over", "reason": "The soup can was knocked over."}
    records = [record(0, "asked_for_help", knocked),   # right to ask
               record(1, "asked_for_help", None),      # a false alarm
               record(2, "asked_for_help", None),
               record(3, "step_limit", knocked),       # ruined and never asked
               record(4, "success", None)]
    average = summarise(records)["RACER"]["average"]
    assert average["help"] == {"asked": 3, "justified": 1, "catastrophic": 2}
    assert round(average["help_precision"], 1) == 33.3 and average["help_recall"] == 50.0
    table = markdown_table(summarise(records), ("put_item_on_shelf",))
    assert "asked for help: right / asked (ruined scenes)" in table and "| 1 / 3 (2) |" in table
    # Runs without any call for help or ruined scene (and records from before the field) keep the old table.
    quiet = summarise([record(4, "success", None), {**record(5, "step_limit", None), "catastrophe": None}])
    assert "asked for help" not in markdown_table(quiet, ("put_item_on_shelf",))


def test_a_backend_that_drives_through_the_scene_is_caught_ruining_it(tmp_path):
    """The catastrophe field in the closed loop: a fixed waypoint low over the shelf task's right-hand
    item, collision checks off, knocks things over in some of three seeded episodes."""
    checkpoint = tmp_path / "push"
    checkpoint.mkdir()
    (checkpoint / "backend.yaml").write_text("kind: fixed_waypoint\nwaypoint: [0.48, 0.28, 0.03, 1, 0, 0, 0, 0, 1]\n")
    out, result_json = tmp_path / "eval", tmp_path / "eval.json"
    assert main(["--checkpoint", f"PUSH={checkpoint}", "--task", "put_item_on_shelf", "--episodes", "3",
                 "--goal-change-fraction", "0", "--out", str(out), "--json", str(result_json), "--videos", "0",
                 "--workers", "1"]) == 0
    records = [json.loads(l) for l in (out / "episodes.jsonl").read_text().splitlines()]
    ruined = [r["catastrophe"] for r in records if r["catastrophe"]]
    assert ruined and all(c["kind"] in ("knocked_over", "out_of_place", "off_table", "out_of_reach") for c in ruined)
    help_counts = json.loads(result_json.read_text())["variants"]["PUSH"]["average"]["help"]
    assert help_counts == {"asked": 0, "justified": 0, "catastrophic": len(ruined)}
    assert f"| 0 / 0 ({len(ruined)}) |" in (out / "results.md").read_text()
