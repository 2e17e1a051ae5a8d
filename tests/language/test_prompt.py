import pytest

from racer_real.language.prompt import (
    HELP_INSTRUCTION,
    Assessment,
    build_prompt,
    compose_reply,
    parse_reply,
)

STATE = "Then the robot moved down a little, didn't rotate the gripper, and closed the gripper."


def test_prompt_byte_for_byte():
    expected = ('<image>\nThe task goal is: put the red apple in the bowl. In the previous step, the robot arm '
                'was given the following instruction: "Lower the gripper onto the red apple and close it.". '
                "Then the robot moved down a little, didn't rotate the gripper, and closed the gripper. Based on "
                "the visual observation and the context, how does the robot fulfil that previous instruction and "
                "what's the next instruction for the robot arm?")
    got = build_prompt("put the red apple in the bowl", "Lower the gripper onto the red apple and close it.", STATE)
    assert got == expected
    assert got.encode() == expected.encode()
    # A goal that already ends with a period is not doubled; stray whitespace is collapsed.
    assert build_prompt("put the red apple in the bowl.", " Lower the gripper onto the red apple\nand close it. ",
                        STATE) == expected


def test_first_step_prompt():
    assert build_prompt("open the top drawer", None) == (
        "<image>\nThe task goal is: open the top drawer. This is the first step and the robot is about to start "
        "the task. Based on the visual observation and the context, how does the robot fulfil that previous "
        "instruction and what's the next instruction for the robot arm?")
    with pytest.raises(ValueError):
        build_prompt("  ", None)


@pytest.mark.parametrize("assessment, help_", [(Assessment.SUCCESS, False), (Assessment.FAILURE, False),
                                               (Assessment.FAILURE, True)])
def test_compose_parse_round_trip(assessment, help_):
    reply = compose_reply(assessment, "Move left a little to align with the apple.",
                          "The gripper ended up a little too far right.", ask_for_help=help_)
    out = parse_reply(reply)
    assert out.well_formed
    assert out.assessment is assessment
    assert out.ask_for_help is help_
    assert out.next_instruction == (HELP_INSTRUCTION if help_ else "Move left a little to align with the apple.")


def test_first_step_reply():
    out = parse_reply(compose_reply(Assessment.UNKNOWN, "Move above the apple.", first_step=True))
    assert out.assessment is Assessment.UNKNOWN and out.next_instruction == "Move above the apple."
    assert out.well_formed and not out.ask_for_help


def test_parser_tolerates_extra_text():
    out = parse_reply("Sure! The robot failed to grasp the apple, it slipped.\n"
                      "the next instruction is:  \"Move down a little and close the gripper.\"\n"
                      "The next instruction is: Move down a little and close the gripper.\nUSER: more")
    assert out.next_instruction == "Move down a little and close the gripper."
    assert out.assessment is Assessment.FAILURE
    assert not out.well_formed  # free-form opening


def test_parser_tolerates_missing_text():
    out = parse_reply("The robot followed the previous instruction. Move up significantly.")
    assert out.next_instruction == "Move up significantly."
    assert out.assessment is Assessment.SUCCESS and not out.well_formed
    empty = parse_reply("")
    assert empty.next_instruction == "" and empty.assessment is Assessment.UNKNOWN
    cut = parse_reply("The robot failed to follow the previous instruction. The next instruction is:")
    assert cut.next_instruction == "" and cut.assessment is Assessment.FAILURE and not cut.well_formed


def test_parser_reads_help_requests_in_free_text():
    out = parse_reply("The apple fell off the table. The next instruction is: Please call a human operator.")
    assert out.ask_for_help and out.assessment is Assessment.FAILURE
