"""Encoder throughput, candle (dexforge-encoders) beside torch, same weights, threads and frames.

    .dexforge/refvenv/bin/python scripts/gen_encoder_fixtures.py --full --out /tmp/enc_full
    .dexforge/refvenv/bin/python scripts/bench_encoders.py /tmp/enc_full --threads 2 --repeats 3

Times the network on the same normalised 224x224 frames at batch 1 and 32 (medians), runs the Rust
example `bench_encoders` with RAYON_NUM_THREADS set to the same thread count, measures each side's
f32 matmul peak (2048^3) and counts each network's FLOPs with torch's FlopCounterMode, then prints
one markdown table.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np
import torch
from safetensors.torch import load_file
from torch.utils.flop_counter import FlopCounterMode

import open_clip
import torchvision
from timm.models.vision_transformer import VisionTransformer

sys.path.insert(0, os.path.dirname(__file__))
from encoder_frames import frames  # noqa: E402
from gen_encoder_fixtures import IMAGENET  # noqa: E402

CLIP_NORM = dict(mean=open_clip.constants.OPENAI_DATASET_MEAN, std=open_clip.constants.OPENAI_DATASET_STD)


def models(d):
    vit = VisionTransformer(img_size=224, patch_size=16, num_classes=0, embed_dim=768, depth=12, num_heads=12)
    vit.load_state_dict(torch.load(os.path.join(d, "vit_dino.pth")))
    v2 = VisionTransformer(img_size=518, patch_size=14, num_classes=0, init_values=1e-5, dynamic_img_size=True,
                           embed_dim=768, depth=12, num_heads=12)
    v2.load_state_dict(load_file(os.path.join(d, "vit_dinov2.safetensors")))
    vcfg = open_clip.model.CLIPVisionCfg(layers=12, width=768, head_width=64, patch_size=16, image_size=224)
    tcfg = open_clip.model.CLIPTextCfg(context_length=77, vocab_size=49408, width=512, heads=8, layers=12)
    clip = open_clip.model.CLIP(embed_dim=512, vision_cfg=vcfg, text_cfg=tcfg, quick_gelu=True)
    clip.load_state_dict(torch.load(os.path.join(d, "clip.pt")))
    rn = torchvision.models.resnet50()
    rn.fc = torch.nn.Identity()
    sd = torch.load(os.path.join(d, "r3m.pt"))["r3m"]
    rn.load_state_dict({k[len("module.convnet."):]: v for k, v in sd.items() if k.startswith("module.convnet.")})
    return [
        ("dino-vitb16", lambda x: vit.forward_features(x)[:, 0], IMAGENET),
        ("dinov2-vitb14", lambda x: v2.forward_features(x)[:, 0], IMAGENET),
        ("clip-vitb16", clip.encode_image, CLIP_NORM),
        ("r3m-resnet50", rn, IMAGENET),
    ], [vit, v2, clip, rn]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", default=None, help="comma-separated encoder names")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    a, b = torch.randn(2048, 2048), torch.randn(2048, 2048)
    a @ b
    best = min(_t(lambda: a @ b) for _ in range(5))
    torch_peak = 2 * 2048**3 / best / 1e9
    m = 32 * 197
    shapes = [(768, 2304), (768, 768), (768, 3072), (3072, 768)]
    mats = [(torch.randn(m, k), torch.randn(k, n)) for k, n in shapes]
    t0 = time.perf_counter()
    for x, w in mats:
        x @ w
    torch_block = sum(2 * m * k * n for k, n in shapes) / (time.perf_counter() - t0) / 1e9
    table, flops = {}, {}
    nets, mods = models(args.dir)
    for m in mods:
        m.eval()
    with torch.no_grad():
        for name, fn, norm in nets:
            if args.only and name not in args.only.split(","):
                continue
            for batch in (1, 32):
                px = torch.from_numpy(frames(batch, 224, 224)).permute(0, 3, 1, 2).float() / 255.0
                mean, std = torch.tensor(norm["mean"]).view(1, 3, 1, 1), torch.tensor(norm["std"]).view(1, 3, 1, 1)
                x = (px - mean) / std
                if batch == 1:
                    with FlopCounterMode(display=False) as fc:
                        fn(x)
                    flops[name] = fc.get_total_flops()
                fn(x)
                runs = args.repeats * 3 if batch == 1 else args.repeats
                table[(name, batch)] = {"torch": batch / statistics.median(_t(lambda: fn(x)) for _ in range(runs))}
    del mods, nets
    env = dict(os.environ, RAYON_NUM_THREADS=str(args.threads))
    if args.only:
        env["BENCH_ONLY"] = args.only
    out = subprocess.run(["cargo", "run", "--release", "-q", "-p", "dexforge-encoders", "--example", "bench_encoders",
                          "--", args.dir, str(args.repeats)], env=env, capture_output=True, text=True, check=True)
    candle_peak = candle_block = own_block = None
    for line in out.stdout.splitlines():
        r = json.loads(line)
        if "matmul_gflops" in r:
            candle_peak = r["matmul_gflops"]
        elif "vit_block_gemm_gflops" in r:
            candle_block = r["vit_block_gemm_gflops"]
        elif "vit_block_own_gemm_gflops" in r:
            own_block = r["vit_block_own_gemm_gflops"]
        else:
            table[(r["encoder"], r["batch"])]["candle"] = r["fps"]
            if "encode_fps" in r:
                table[(r["encoder"], r["batch"])]["encode"] = r["encode_fps"]
    peak = max(torch_peak, candle_peak)
    print(f"torch {torch.__version__}, {args.threads} threads; f32 matmul 2048^3: torch {torch_peak:.1f} GFLOP/s, "
          f"candle {candle_peak:.1f} GFLOP/s; peak = {peak:.1f}")
    print(f"ViT-B block GEMMs at batch 32: torch {torch_block:.1f} GFLOP/s, candle's matmul {candle_block:.1f} GFLOP/s, "
          f"dexforge-encoders' ViT GEMM {own_block:.1f} GFLOP/s")
    print("| encoder | GFLOP/frame | batch | torch frames/s | candle frames/s | candle/torch | candle % of peak | candle encode() frames/s |")
    print("|---|---|---|---|---|---|---|---|")
    for (name, batch), r in table.items():
        g = flops[name] / 1e9
        c = r.get("candle", float("nan"))
        print(f"| {name} | {g:.1f} | {batch} | {r['torch']:.2f} | {c:.2f} | {c / r['torch']:.2f} | "
              f"{100 * c * g / peak:.0f}% | {r.get('encode', float('nan')):.2f} |")


def _t(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
