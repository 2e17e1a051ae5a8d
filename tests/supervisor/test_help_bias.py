"""The supervisor's help bias: a logit added where the catastrophic opening parts from the failure one."""

from racer_real.language.prompt import CATASTROPHIC_OPENING, FAILURE_OPENING, Assessment
from racer_real.supervisor import Supervisor, SupervisorConfig, train_supervisor
from racer_real.supervisor.config import TinyLlavaConfig, TrainSettings
from racer_real.supervisor.data import samples_from_episodes
from racer_real.supervisor.infer import help_branch_tokens

SMALL = TinyLlavaConfig(image_size=64, patch_size=16, vision_hidden=64, vision_layers=1, text_hidden=128,
                        text_layers=2, text_intermediate=344, vocab_size=512, max_positions=512)


def test_a_help_bias_turns_a_failure_reply_into_a_call_for_help(episodes, tmp_path):
    samples = list(samples_from_episodes(episodes, "rich", image_size=(64, 64)))
    failed = [s for s in samples if s.assessment is Assessment.FAILURE and not s.ask_for_help]
    catastrophic = [s for s in samples if s.ask_for_help]
    assert failed and catastrophic
    # Failures three times as often as catastrophes: unbiased, a failure scene gets the failure opening.
    config = SupervisorConfig(tiny=SMALL, train=TrainSettings(batch_size=4, max_steps=80, lr=3e-3, warmup_steps=2,
                                                              checkpoint_every=100, max_new_tokens=12))
    train_supervisor(config, failed * 3 + catastrophic, tmp_path, progress=False)
    s = failed[0]

    plain = Supervisor.from_pretrained(tmp_path).next_instruction(s.image, s.goal, s.prev_instruction,
                                                                  s.state_description)
    assert plain.raw.startswith(FAILURE_OPENING) and not plain.ask_for_help
    biased = Supervisor.from_pretrained(tmp_path, help_bias=1e3).next_instruction(
        s.image, s.goal, s.prev_instruction, s.state_description)
    assert biased.raw.startswith(CATASTROPHIC_OPENING) and biased.ask_for_help


def test_the_help_branch_ends_at_the_first_token_the_two_openings_differ(episodes):
    from racer_real.supervisor.data import corpus
    from racer_real.supervisor.tokenizer import train_tokenizer

    tokenizer = train_tokenizer(corpus(samples_from_episodes(episodes, "rich", image_size=(64, 64))),
                                vocab_size=512)
    branch = help_branch_tokens(tokenizer)
    text = tokenizer.decode(list(branch))
    assert CATASTROPHIC_OPENING.startswith(text.strip()) and not FAILURE_OPENING.startswith(text.strip())
    assert FAILURE_OPENING.startswith(tokenizer.decode(list(branch[:-1])).strip())
