from racer_real.language.semantics import agreement_parts, instructions_agree, read_instruction


def test_read_instruction():
    s = read_instruction("Move left a little and lower down, then grasp the red apple.", ["red apple", "bowl"])
    assert s.directions == {"left", "down"} and s.gripper == "close" and s.objects == {"red apple"}
    assert read_instruction("Open the gripper to release it over the bowl.", ["bowl"]).gripper == "open"


def test_agreement_needs_same_direction_gripper_and_object():
    names = ["red apple", "green pear"]
    assert instructions_agree("Move forward to the red apple.", "Go forwards a bit towards the red apple.", names)
    assert not instructions_agree("Move forward to the red apple.", "Move backward to the red apple.", names)
    assert not instructions_agree("Move forward to the red apple.", "Move forward to the green pear.", names)
    assert agreement_parts("Move forward and grasp the red apple.", "Move backward to the green pear.", names) == \
        {"directions": False, "gripper": False, "objects": False}
    assert agreement_parts("Move forward to the red apple.", "Move backward to the red apple.", names) == \
        {"directions": False, "gripper": True, "objects": True}


def test_objects_agree_when_the_generated_ones_are_among_the_annotated():
    names = ["lemon", "blue bowl", "apple"]
    annotated = "Move down a little to reach the lemon next to the blue bowl."
    assert instructions_agree("Move down slightly to reach the lemon.", annotated, names)  # the random extra
    assert not instructions_agree("Move down slightly to reach the apple.", annotated, names)  # a wrong one
    assert not instructions_agree("Move down slightly.", annotated, names)  # no object at all
    assert not instructions_agree("Move down to the lemon near the apple.", annotated, names)  # a wrong extra
    assert instructions_agree("Move up.", "Move up a lot.", names)  # nothing named on either side


def test_every_gripper_phrasing_of_the_template_annotator_is_read():
    from racer_real.annotation.template import CLOSE, OPEN

    for phrase in OPEN:
        assert read_instruction(f"Move down a bit and {phrase}.").gripper == "open", phrase
    for phrase in CLOSE:
        assert read_instruction(f"Move down a bit and {phrase}.").gripper == "close", phrase
