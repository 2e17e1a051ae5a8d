"""The template annotator fills every field, agrees with the heuristic and varies its phrasing."""

import collections

from annotation_synth import BUTTONS, OBJECTS, button_episode, fruit_episode

from racer_real.annotation.context import step_contexts
from racer_real.annotation.template import annotate_template
from racer_real.annotation.validate import problems
from racer_real.dataset.stats import LANGUAGE_FIELDS, words
from racer_real.language.semantics import read_instruction


def _labels(episode, seed=0):
    contexts = step_contexts(episode, OBJECTS)
    return contexts, annotate_template(contexts, OBJECTS, seed=seed, episode_key=episode.episode_id)


def test_every_field_of_every_step_is_filled_and_consistent():
    episode = fruit_episode()
    contexts, labels = _labels(episode)
    assert [c.phase for c in contexts] == ["align", "align", "grasp", "lift", "carry", "release", "retreat", "done"]
    assert [c.status for c in contexts][:3] == ["start", "failure", "expert"]
    for ctx, lab in zip(contexts, labels):
        assert all(getattr(lab, f).strip() for f in LANGUAGE_FIELDS), lab
        assert problems(ctx, OBJECTS, lab.simple, lab.rich, lab.rich_no_failure_analysis) == []
    # the failure state: rich explains the mistake (4 cm right), the correction goes left
    failure = labels[1]
    assert "too far right" in failure.rich and "too far right" not in failure.rich_no_failure_analysis
    assert read_instruction(failure.rich_no_failure_analysis).directions == {"left"}
    assert failure.simple == "move left"
    # the perturbation step is labelled with the expert's action (down onto the apple), not the mistake
    assert read_instruction(labels[0].rich_no_failure_analysis).directions == contexts[0].change.directions
    assert labels[2].simple == "grasp the apple" and read_instruction(labels[2].rich).gripper == "close"
    assert labels[5].simple == "release the apple" and "bowl" in labels[5].rich
    assert labels[2].heuristic == "move down significantly and close the gripper allowing collisions"


def test_buttons_are_pressed_never_held():
    # The expert closes the fingers on its way to the first button: that is no grasp, so nothing is
    # "in the hand" and the move to the second button is no carry (the oracle once said "bring the
    # red button over to the green button", and the actor went back to the red one).
    episode = button_episode()
    contexts = step_contexts(episode, BUTTONS)
    labels = annotate_template(contexts, BUTTONS, seed=0, episode_key=episode.episode_id)
    assert [c.phase for c in contexts] == ["align", "press", "back_off", "align", "press", "back_off", "done"]
    assert all(c.held is None for c in contexts)
    assert [lab.simple for lab in labels[:5]] == ["move to the red button", "press the red button", "move up",
                                                   "move to the green button", "press the green button"]
    for seed in range(20):
        for ctx, lab in zip(contexts, annotate_template(contexts, BUTTONS, seed=seed, episode_key="e")):
            assert problems(ctx, BUTTONS, lab.simple, lab.rich, lab.rich_no_failure_analysis) == []
            assert not any(w in lab.rich for w in ("hand", "held", "grasp", "grab", "carry", "bring the red")), lab.rich
            first_named = min((b for b in BUTTONS if b.name in lab.rich), key=lambda b: lab.rich.index(b.name),
                              default=None)
            assert ctx.status == "done" or first_named == ctx.target, (ctx.phase, lab.rich)


def test_catastrophic_step_asks_for_help():
    _, labels = _labels(fruit_episode(catastrophic=True))
    assert labels[-1].simple == "ask for help"
    assert labels[-1].rich.startswith("The lemon fell off the table.") and "ask a human for help" in labels[-1].rich
    assert "lemon" not in labels[-1].rich_no_failure_analysis


def test_deterministic_per_seed_and_varied_across_seeds():
    episode = fruit_episode()
    assert _labels(episode, 5)[1] == _labels(episode, 5)[1]
    phrasings = collections.defaultdict(set)
    for seed in range(40):
        contexts, labels = _labels(episode, seed)
        for ctx, lab in zip(contexts, labels):
            assert problems(ctx, OBJECTS, lab.simple, lab.rich, lab.rich_no_failure_analysis) == []
            phrasings[ctx.index].add(lab.rich)
    assert all(len(v) >= 15 for i, v in phrasings.items() if i != 7), {i: len(v) for i, v in phrasings.items()}
    rich = [len(words(t)) for v in phrasings.values() for t in v]
    assert 12 <= sum(rich) / len(rich) <= 30  # the paper's rich instructions average 18.28 words
