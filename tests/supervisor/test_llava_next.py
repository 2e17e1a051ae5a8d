"""The paper-size path (LLaVA-NeXT + LoRA through peft), exercised on a tiny random checkpoint."""


import pytest
import torch
from transformers import (CLIPVisionConfig, LlamaConfig, LlavaNextConfig, LlavaNextForConditionalGeneration,
                          LlavaNextImageProcessorPil, LlavaNextProcessor)

from racer_real.supervisor import Supervisor, load_supervisor_config, train_supervisor
from racer_real.supervisor.config import LoraSettings
from racer_real.supervisor.data import corpus, samples_from_episodes
from racer_real.supervisor.encoding import encode_prompt
from racer_real.supervisor.model import attach_lora, load_pretrained
from racer_real.supervisor.tokenizer import train_tokenizer

from test_tiny_llava import REPO

_PINPOINTS = [[32, 32], [32, 64], [64, 32], [64, 64]]


@pytest.fixture(scope="module")
def samples(episodes):
    return list(samples_from_episodes(episodes, "rich", image_size=(64, 40)))


@pytest.fixture(scope="module")
def checkpoint(samples, tmp_path_factory):
    """A random-initialised LlavaNextForConditionalGeneration saved like a downloaded checkpoint."""
    tok = train_tokenizer(corpus(samples), vocab_size=512)
    config = LlavaNextConfig(
        vision_config=CLIPVisionConfig(hidden_size=32, intermediate_size=64, num_hidden_layers=1,
                                       num_attention_heads=2, image_size=32, patch_size=8),
        text_config=LlamaConfig(hidden_size=64, intermediate_size=128, num_hidden_layers=2, num_attention_heads=2,
                                num_key_value_heads=2, vocab_size=len(tok), max_position_embeddings=2048,
                                pad_token_id=tok.pad_token_id, bos_token_id=tok.bos_token_id,
                                eos_token_id=tok.eos_token_id),
        image_token_index=tok.convert_tokens_to_ids("<image>"), image_grid_pinpoints=_PINPOINTS,
        vision_feature_select_strategy="default", vision_feature_layer=-1)
    torch.manual_seed(0)
    model = LlavaNextForConditionalGeneration(config)
    processor = LlavaNextProcessor(
        image_processor=LlavaNextImageProcessorPil(size={"shortest_edge": 32}, crop_size={"height": 32, "width": 32},
                                                   image_grid_pinpoints=_PINPOINTS),
        tokenizer=tok, patch_size=8, vision_feature_select_strategy="default", num_additional_image_tokens=1,
        chat_template=tok.chat_template)
    directory = tmp_path_factory.mktemp("llava_next_tiny")
    model.save_pretrained(directory)
    processor.save_pretrained(directory)
    return directory


def test_lora_targets_the_language_model_only(checkpoint, samples):
    loaded = load_pretrained(checkpoint, "llava_next")
    s = samples[1]
    enc = encode_prompt(loaded.processor, s.image, s.prompt)
    image_tokens = int((enc["input_ids"] == loaded.model.config.image_token_index).sum())
    with torch.no_grad():
        base_logits = loaded.model(**enc).logits  # the processor's image-token count matches the tower
    assert image_tokens > 16  # anyres tiling: base view plus crops
    peft_model = attach_lora(loaded.model, LoraSettings(enabled=True, r=8, alpha=16, dropout=0.0))
    lora_modules = [n for n, _ in peft_model.named_modules() if n.endswith("lora_A")]
    assert lora_modules and all("language_model" in n for n in lora_modules)
    assert not any("vision_tower" in n for n in lora_modules)
    trainable = {n for n, p in peft_model.named_parameters() if p.requires_grad}
    assert any("multi_modal_projector" in n for n in trainable)
    assert not any("vision_tower" in n for n in trainable)
    with torch.no_grad():  # LoRA B starts at zero: attaching changes nothing
        torch.testing.assert_close(peft_model(**enc).logits, base_logits)


@pytest.mark.parametrize("merge", [True, False])
def test_lora_trains_generates_and_round_trips(checkpoint, samples, tmp_path, merge):
    config = load_supervisor_config(REPO / "training" / "supervisor_paper.yaml", overrides={
        "pretrained_dir": str(checkpoint), "torch_dtype": "float32",
        "lora": {"r": 8, "alpha": 16, "dropout": 0.0, "merge_on_save": merge},
        "train": {"batch_size": 2, "max_steps": 2, "lr": 1e-2, "warmup_steps": 1, "max_new_tokens": 6}})
    result = train_supervisor(config, samples, tmp_path, progress=False)
    assert result.steps == 2 and all(torch.isfinite(torch.tensor(result.losses)))
    assert (tmp_path / "adapter").is_dir() is not merge
    supervisor = Supervisor.from_pretrained(tmp_path)
    s = samples[1]
    out = supervisor.next_instruction(s.image, s.goal, s.prev_instruction, s.state_description)
    assert out.raw == Supervisor.from_pretrained(tmp_path).generate_reply(s.image, s.prompt, 6)
    # Trained adapters moved the weights away from the random base.
    base = load_pretrained(checkpoint, "llava_next")
    enc = encode_prompt(base.processor, s.image, s.prompt, config.system_prompt)
    with torch.no_grad():
        assert not torch.allclose(base.model(**enc).logits, supervisor.model.model(**enc).logits)
