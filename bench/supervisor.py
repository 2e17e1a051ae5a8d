"""Supervisor cost on this CPU: generation latency per step and parameter counts.

Compares the default tiny LlavaForConditionalGeneration with a LLaVA-NeXT model of the same
width (its anyres tiling spends more image tokens on the 848 x 480 front image), and counts the
parameters of the paper-size llama3-llava-next-8b on the meta device (no weights allocated).
Weights are random: latency does not depend on their values, and every reply is forced to the
same number of new tokens.

    python bench/supervisor.py [--repeats 10] [--new-tokens 40] [--threads 1] [--json out.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import re
import time

import numpy as np
import torch
from transformers import (CLIPVisionConfig, LlamaConfig, LlavaNextConfig, LlavaNextForConditionalGeneration,
                          LlavaNextImageProcessorPil, LlavaNextProcessor)

from racer_real.language.heuristic import robot_state_description
from racer_real.language.prompt import Assessment, build_prompt, compose_reply
from racer_real.contracts import Waypoint
from racer_real.supervisor.config import LoraSettings, TinyLlavaConfig
from racer_real.supervisor.encoding import encode_prompt
from racer_real.supervisor.model import SupervisorModel, build_tiny_llava, count_parameters
from racer_real.supervisor.tokenizer import train_tokenizer


def _corpus() -> list[str]:
    """Representative prompts and replies for the tokenizer (the real one trains on the store)."""
    rng = np.random.default_rng(0)
    texts = []
    for i in range(200):
        a = Waypoint(position=rng.uniform(0.3, 0.6, 3), quat_xyzw=[1, 0, 0, 0], gripper_open=bool(i % 2),
                     ignore_collision=False)
        b = Waypoint(position=a.position + rng.normal(0, 0.05, 3), quat_xyzw=[1, 0, 0, 0], gripper_open=bool(i % 3),
                     ignore_collision=False)
        state = robot_state_description(a, b)
        colour = ["red", "green", "yellow", "blue"][i % 4]
        instr = f"Move the gripper above the {colour} apple on the left side of the table, then lower it."
        texts.append(build_prompt(f"put the {colour} apple in the bowl", instr, state))
        texts.append(compose_reply(Assessment.SUCCESS, instr, "The gripper is now aligned."))
    return texts


def _llava_next_peer(tokenizer, tiny: TinyLlavaConfig) -> SupervisorModel:
    """LLaVA-NeXT with the tiny model's widths and a 224 px base view (anyres 2x2 grid at most)."""
    pinpoints = [[224, 224], [224, 448], [448, 224], [448, 448]]
    config = LlavaNextConfig(
        vision_config=CLIPVisionConfig(hidden_size=tiny.vision_hidden, intermediate_size=4 * tiny.vision_hidden,
                                       num_hidden_layers=tiny.vision_layers, num_attention_heads=tiny.vision_heads,
                                       image_size=tiny.image_size, patch_size=tiny.patch_size),
        text_config=LlamaConfig(hidden_size=tiny.text_hidden, intermediate_size=tiny.text_intermediate,
                                num_hidden_layers=tiny.text_layers, num_attention_heads=tiny.text_heads,
                                num_key_value_heads=tiny.text_heads, vocab_size=len(tokenizer),
                                max_position_embeddings=4096, pad_token_id=tokenizer.pad_token_id,
                                eos_token_id=tokenizer.eos_token_id, bos_token_id=tokenizer.bos_token_id),
        image_token_index=tokenizer.convert_tokens_to_ids("<image>"), image_grid_pinpoints=pinpoints,
        vision_feature_select_strategy="default", vision_feature_layer=-1)
    processor = LlavaNextProcessor(
        image_processor=LlavaNextImageProcessorPil(size={"shortest_edge": tiny.image_size},
                                                   crop_size={"height": tiny.image_size, "width": tiny.image_size},
                                                   image_grid_pinpoints=pinpoints),
        tokenizer=tokenizer, patch_size=tiny.patch_size, vision_feature_select_strategy="default",
        num_additional_image_tokens=1, chat_template=tokenizer.chat_template)
    return SupervisorModel(model=LlavaNextForConditionalGeneration(config).eval(), processor=processor)


def _paper_config() -> LlavaNextConfig:
    """llama3-llava-next-8b: CLIP ViT-L/14 at 336 px + Llama-3-8B (values from the published configs)."""
    return LlavaNextConfig(
        vision_config=CLIPVisionConfig(hidden_size=1024, intermediate_size=4096, num_hidden_layers=24,
                                       num_attention_heads=16, image_size=336, patch_size=14, projection_dim=768),
        text_config=LlamaConfig(hidden_size=4096, intermediate_size=14336, num_hidden_layers=32,
                                num_attention_heads=32, num_key_value_heads=8, vocab_size=128256,
                                max_position_embeddings=8192, rope_theta=500000.0),
        image_token_index=128256, vision_feature_select_strategy="default", vision_feature_layer=-2,
        image_grid_pinpoints=[[336, 672], [672, 336], [672, 672], [1008, 336], [336, 1008]])


def _lora_parameters(model: torch.nn.Module, lora: LoraSettings) -> int:
    """LoRA adds r x (in + out) per targeted linear layer."""
    pattern = re.compile(lora.target_regex)
    return sum(lora.r * (m.in_features + m.out_features) for name, m in model.named_modules()
               if isinstance(m, torch.nn.Linear) and pattern.fullmatch(name))


def _latency(supervisor: SupervisorModel, image: np.ndarray, previous: np.ndarray, prompt: str, new_tokens: int,
             repeats: int):
    def encode():  # a tower of the change also reads the frame before
        return encode_prompt(supervisor.processor, image, prompt, previous_image=previous,
                             image_input=supervisor.image_input)
    enc = encode()
    times, encode_times = [], []
    with torch.inference_mode():
        supervisor.model.generate(**enc, max_new_tokens=2, min_new_tokens=2, do_sample=False)  # warm-up
        for _ in range(repeats):
            t0 = time.perf_counter()
            enc = encode()
            t1 = time.perf_counter()
            supervisor.model.generate(**enc, max_new_tokens=new_tokens, min_new_tokens=new_tokens, do_sample=False)
            times.append(time.perf_counter() - t1)
            encode_times.append(t1 - t0)
    return int(enc["input_ids"].shape[1]), np.array(encode_times) * 1e3, np.array(times) * 1e3


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--new-tokens", type=int, default=40, help="reply length forced on every call")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest on a shared CPU)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)

    tokenizer = train_tokenizer(_corpus(), vocab_size=1024)
    tiny_cfg = TinyLlavaConfig()
    models = {"tiny Llava (default)": build_tiny_llava(tiny_cfg, tokenizer),
              "tiny Llava, change from the frame before": build_tiny_llava(
                  dataclasses.replace(tiny_cfg, image_input="change"), tokenizer),
              "tiny-width LLaVA-NeXT (peer)": _llava_next_peer(tokenizer, tiny_cfg)}
    image, previous = np.random.default_rng(args.seed).integers(0, 255, (2, 480, 848, 3), dtype=np.uint8)  # D455
    corpus = _corpus()
    prompt = corpus[0]

    rows = []
    for name, supervisor in models.items():
        supervisor.model.eval()
        length, enc_ms, gen_ms = _latency(supervisor, image, previous, prompt, args.new_tokens, args.repeats)
        rows.append({"model": name, "parameters": count_parameters(supervisor.model), "prompt_tokens": length,
                     "encode_ms_median": float(np.median(enc_ms)),
                     "generate_ms_median": float(np.median(gen_ms)), "generate_ms_p90": float(np.percentile(gen_ms, 90))})

    with torch.device("meta"):
        paper = LlavaNextForConditionalGeneration(_paper_config())
    paper_lora = _lora_parameters(paper, LoraSettings(enabled=True))
    paper_row = {"model": "llama3-llava-next-8b (paper, meta device)", "parameters": count_parameters(paper),
                 "lora_r128_parameters": paper_lora}

    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, torch {torch.__version__} with {args.threads} thread(s)")
    print(f"{args.repeats} replies of {args.new_tokens} new tokens each, greedy, on a 848x480 image\n")
    print(f"{'model':44s} {'params':>12s} {'prompt tok':>10s} {'encode ms':>10s} {'gen ms med':>11s} {'gen ms p90':>11s}")
    for r in rows:
        print(f"{r['model']:44s} {r['parameters']:12,d} {r['prompt_tokens']:10d} {r['encode_ms_median']:10.1f} "
              f"{r['generate_ms_median']:11.1f} {r['generate_ms_p90']:11.1f}")
    print(f"{paper_row['model']:44s} {paper_row['parameters']:12,d}   (LoRA r 128 on the language model: "
          f"{paper_lora:,d} trainable)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "paper": paper_row, "threads": args.threads, "new_tokens": args.new_tokens,
                       "repeats": args.repeats, "cpus": os.cpu_count()}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
