from transformers import AutoTokenizer

from racer_real.supervisor.data import corpus, samples_from_episodes
from racer_real.supervisor.tokenizer import train_tokenizer


def test_tokenizer_round_trip(episodes, tmp_path):
    tok = train_tokenizer(corpus(samples_from_episodes(episodes)), vocab_size=600)
    assert 300 < len(tok) <= 600
    text = "Grasp the Über-mug (ø 8 cm) — then lift it."  # unseen words still encode, byte by byte
    enc = tok(text, add_special_tokens=False)
    assert "token_type_ids" not in enc  # they break LLaVA's generate()
    assert tok.decode(enc["input_ids"]) == text
    assert tok.convert_tokens_to_ids("<image>") != tok.unk_token_id
    assert len(tok("<image>", add_special_tokens=False)["input_ids"]) == 1
    tok.save_pretrained(tmp_path)
    loaded = AutoTokenizer.from_pretrained(tmp_path)
    assert loaded(text, add_special_tokens=False)["input_ids"] == enc["input_ids"]
    assert loaded.apply_chat_template([{"role": "user", "content": "hi"}], tokenize=False,
                                      add_generation_prompt=True) == "<s>USER: hi\nASSISTANT:"
