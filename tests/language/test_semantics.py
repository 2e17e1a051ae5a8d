from racer_real.language.semantics import instructions_agree, read_instruction


def test_read_instruction():
    s = read_instruction("Move left a little and lower down, then grasp the red apple.", ["red apple", "bowl"])
    assert s.directions == {"left", "down"} and s.gripper == "close" and s.objects == {"red apple"}
    assert read_instruction("Open the gripper to release it over the bowl.", ["bowl"]).gripper == "open"


def test_agreement_needs_same_direction_gripper_and_object():
    names = ["red apple", "green pear"]
    assert instructions_agree("Move forward to the red apple.", "Go forwards a bit towards the red apple.", names)
    assert not instructions_agree("Move forward to the red apple.", "Move backward to the red apple.", names)
    assert not instructions_agree("Move forward to the red apple.", "Move forward to the green pear.", names)
