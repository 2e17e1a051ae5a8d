import pytest

from racer_real.errors import ConfigError
from racer_real.language.prompt import HELP_INSTRUCTION, Assessment, parse_reply
from racer_real.supervisor.data import samples_from_episode, samples_from_episodes

from supervisor_support import make_episode


def test_expert_episode_samples():
    samples = samples_from_episode(make_episode(0), "rich", image_size=(32, 24))
    assert [s.step_index for s in samples] == [0, 1, 2]  # the final keyframe has no instruction
    first = samples[0]
    assert first.prev_instruction is None and first.assessment is Assessment.UNKNOWN
    assert "This is the first step and the robot is about to start the task." in first.prompt
    assert first.image.shape == (24, 32, 3)
    second = samples[1]
    assert second.prev_instruction == first.next_instruction
    assert second.state_description.startswith("Then the robot moved")
    assert second.assessment is Assessment.SUCCESS
    for s in samples:
        parsed = parse_reply(s.target)
        assert parsed.well_formed and parsed.next_instruction == s.next_instruction


def test_failure_and_recovery():
    samples = samples_from_episode(make_episode(1, perturb=True), "rich")
    after_mistake = samples[2]
    assert after_mistake.assessment is Assessment.FAILURE and not after_mistake.ask_for_help
    assert "too far right" in after_mistake.target
    assert samples[3].assessment is Assessment.SUCCESS


def test_catastrophic_asks_for_help():
    last = samples_from_episode(make_episode(2, perturb=True, catastrophic=True), "rich")[-1]
    assert last.ask_for_help and last.assessment is Assessment.FAILURE
    assert last.next_instruction == HELP_INSTRUCTION
    assert "knocked off the table" in last.target
    assert parse_reply(last.target).ask_for_help


def test_variants_select_the_field():
    episode = make_episode(1, perturb=True)
    simple = samples_from_episode(episode, "simple")
    nfa = samples_from_episode(episode, "rich_no_failure_analysis")
    for s, step in zip(simple, [episode.steps[s.step_index] for s in simple]):
        assert s.next_instruction == step.instructions.simple
    assert all("too far" not in s.target for s in nfa)  # no failure analysis anywhere
    with pytest.raises(ConfigError):
        samples_from_episode(episode, "fancy")


def test_many_episodes(episodes):
    samples = list(samples_from_episodes(episodes, "rich"))
    assert {s.episode_id for s in samples} == {e.episode_id for e in episodes}
    assert sum(s.ask_for_help for s in samples) == 2


def test_samples_keep_their_small_image_only(tmp_path):
    from racer_real.dataset import EpisodeStore

    store = EpisodeStore(tmp_path, create=True)
    episode = store.load(store.write(make_episode(1, perturb=True)))
    samples = samples_from_episode(episode, "rich", image_size=(32, 24))
    # a store's worth of decoded full-size steps would not fit in memory: none is kept
    assert samples and not any("arrays" in vars(step.images) for step in episode.steps)
    assert all(s.image.shape == (24, 32, 3) for s in samples)
