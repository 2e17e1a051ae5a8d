"""`python -m racer_real.evaluation.corrections`: an evaluation replayed with the oracle beside it."""

import json

from racer_real.evaluate import main as evaluate
from racer_real.evaluation import corrections


def test_an_obedient_and_a_stuck_actor_are_told_apart_from_their_logs(tmp_path, capsys):
    # The scripted expert goes where it is told; the fixed waypoint answers every correction by
    # staying where it is. Both through the real server and loop, then replayed from their logs.
    expert, stuck = tmp_path / "expert", tmp_path / "stuck"
    for folder, backend in ((expert, "kind: scripted_expert\n"), (stuck, "kind: fixed_waypoint\n")):
        folder.mkdir()
        (folder / "backend.yaml").write_text(backend)
    out = tmp_path / "eval"
    assert evaluate(["--checkpoint", f"EXPERT={expert}", "--checkpoint", f"STUCK={stuck}", "--task",
                     "pick_and_place_fruit", "--episodes", "1", "--goal-change-fraction", "0", "--max-steps", "6",
                     "--instructions", "oracle", "--videos", "0", "--workers", "1", "--out", str(out)]) == 0
    result_json = tmp_path / "corrections.json"
    assert corrections.main([str(out), "--no-progress", "--json", str(result_json)]) == 0
    result = json.loads(result_json.read_text())
    assert result["episodes"] == 2 and result["diverged"] == []  # the replay kept to both logs
    by_key = {}
    for move in result["moves"]:
        by_key.setdefault(move["key"].split("|")[0], []).append(move)
    obedient, fixed = by_key["EXPERT"], by_key["STUCK"]
    assert len(obedient) == 5 and not any(m["retry"] for m in obedient)
    assert all(abs(m["along"] - 1.0) < 1e-6 and m["left_m"] < 1e-6 for m in obedient)  # it made the asked move
    retries = [m for m in fixed if m["retry"]]
    assert retries and all(m["moved_m"] < 0.01 and m["left_m"] > 0.02 for m in retries)  # told again, stays
    assert "| pick_and_place_fruit | retry |" in capsys.readouterr().out
    # Only the failed episodes: the stuck one.
    assert corrections.main([str(out), "--failed", "--no-progress", "--json", str(result_json)]) == 0
    assert {m["key"].split("|")[0] for m in json.loads(result_json.read_text())["moves"]} == {"STUCK"}


def test_bad_input_exits_2_with_the_reason(tmp_path, capsys):
    assert corrections.main([str(tmp_path)]) == 2
    assert "no episodes.jsonl" in capsys.readouterr().err
    record = {"key": "A|sim|supervisor|open_drawer|0|0", "variant": "A", "task": "open_drawer",
              "instructions": "supervisor", "success": False}
    (tmp_path / "episodes.jsonl").write_text(json.dumps(record) + "\n")
    assert corrections.main([str(tmp_path)]) == 2
    assert "no oracle-instructed episode" in capsys.readouterr().err
