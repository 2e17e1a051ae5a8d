import json

from racer_real.station.__main__ import main


def test_cli_runs_an_expert_episode_and_writes_json_and_a_contact_sheet(tmp_path):
    out = tmp_path / "result.json"
    code = main(["--task", "pick_and_place_fruit", "--episodes", "1", "--seed", "5", "--json", str(out),
                 "--out", str(tmp_path / "sheets")])
    result = json.loads(out.read_text())
    assert code == 0, result
    task = result["tasks"]["pick_and_place_fruit"]
    assert task["episodes"] == 1 and task["successes"] == 1
    assert (tmp_path / "sheets" / "pick_and_place_fruit_seed5.png").stat().st_size > 10_000


def test_unknown_task_is_one_clear_error_line(tmp_path, capsys):
    out = tmp_path / "result.json"
    code = main(["--task", "open_drawers", "--json", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err == ["error: unknown task 'open_drawers'; did you mean 'open_drawer' or 'close_drawer'?"]
    assert json.loads(out.read_text())["error_type"] == "ConfigError"


def test_unreachable_waypoint_reports_clearly():
    import numpy as np
    import pytest

    from racer_real.contracts import Waypoint
    from racer_real.errors import UnreachableError
    from racer_real.station import DrakeStation, load_scenario
    from racer_real.tasks.scene import top_down_grasp

    station = DrakeStation(load_scenario(), task=None, seed=0)
    # Inside the workspace box but behind-and-above no wrist can turn to: pointing straight up at the table edge.
    X = top_down_grasp(np.array([0.84, 0.44, 0.02]), 0.0)
    X[:3, :3] = X[:3, :3] @ np.diag([1.0, -1.0, -1.0])
    with pytest.raises(UnreachableError, match="no IK solution"):
        station.arm.execute(Waypoint.from_pose(X, True, True))
