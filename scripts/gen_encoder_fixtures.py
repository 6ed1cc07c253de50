"""Reference fixtures for dexforge-encoders, produced by the reference libraries themselves.

Each model is built by its library (timm, open_clip, torchvision) with random weights, saved by
torch/safetensors in its public layout, and run on the same uint8 frames through the reference
transforms (torchvision / PIL / open_clip). The Rust tests load the same files and compare.

    .dexforge/refvenv/bin/python scripts/gen_encoder_fixtures.py            # small models (CI)
    .dexforge/refvenv/bin/python scripts/gen_encoder_fixtures.py --full --out /tmp/enc_full

Small models (few layers, small width) go through the same code paths as the full-size ones;
`--full` builds ViT-B/16, ViT-B/14 (DINOv2, 518 grid), CLIP ViT-B/16 and ResNet-50 instead.
"""

import argparse
import json
import os
import sys
from functools import partial

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image
from safetensors.torch import save_file
from torchvision import transforms as T

import open_clip
import timm
import torchvision
from timm.models.vision_transformer import VisionTransformer

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from encoder_frames import frames  # noqa: E402

IMAGENET = dict(mean=(0.485, 0.456, 0.406), std=(0.229, 0.224, 0.225))


def perturb(model, seed, scale=0.05):
    """Moves every parameter and buffer off its init (init values such as LayerScale's 1e-5 or
    BatchNorm's unit statistics would hide mistakes), deterministically."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, t in list(model.named_parameters()) + list(model.named_buffers()):
            if not t.is_floating_point():
                continue
            if "running_var" in name:
                t.copy_(0.5 + torch.rand(t.shape, generator=g))
            elif name.endswith("gamma") or ".ls" in name:
                t.copy_(0.5 + torch.rand(t.shape, generator=g))
            else:
                t.add_(torch.randn(t.shape, generator=g) * scale)
    return model.eval()


class SquarePad:
    """MAPLE's transform: pad right and bottom with zeros to a square (as in its maple.py)."""

    def __call__(self, image):
        w, h = image.size
        m = max(w, h)
        return T.functional.pad(image, (0, 0, m - w, m - h), 0, "constant")


def calibrate(net, x):
    """Sets BatchNorm statistics to those of `x` (train-mode pass, cumulative average), so that a
    random deep ResNet keeps activations of order one, as a trained one does."""
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.reset_running_stats()
            m.momentum = None
    net.train()
    with torch.no_grad():
        net(x)
    return net.eval()


def batch(tf, imgs):
    return torch.stack([tf(Image.fromarray(im)) for im in imgs])


def vit_case(full):
    if full:
        return dict(embed_dim=768, depth=12, num_heads=12)
    return dict(embed_dim=32, depth=2, num_heads=2)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--out", default="sdk/encoders/tests/fixtures")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    torch.manual_seed(0)
    n, h, w = (2, 250, 280)
    imgs = frames(n, h, w)
    cases = []

    def case(name, encoder, ckpt, feats, **extra):
        feats = feats.detach().float().numpy()
        cases.append(dict(name=name, encoder=encoder, checkpoint=ckpt, dim=int(feats.shape[1]),
                          features=[float(v) for v in feats.reshape(-1)], **extra))

    vc = vit_case(args.full)
    heads, depth = vc["num_heads"], vc["depth"]
    pre_dino = T.Compose([T.Resize(256), T.CenterCrop(224), T.ToTensor(), T.Normalize(**IMAGENET)])
    pre_maple = T.Compose([SquarePad(), T.Resize(224), T.ToTensor(), T.Normalize(**IMAGENET)])

    # DINO / MAPLE ViT-B/16 layout (timm VisionTransformer, DINO's eps 1e-6, no head).
    vit = perturb(VisionTransformer(img_size=224, patch_size=16, num_classes=0, qkv_bias=True,
                                    norm_layer=partial(torch.nn.LayerNorm, eps=1e-6), **vc), 1)
    torch.save(vit.state_dict(), os.path.join(args.out, "vit_dino.pth"))
    with torch.no_grad():
        tok = vit.forward_features(batch(pre_dino, imgs))
        case("dino cls", "dino-vitb16", "vit_dino.pth", tok[:, 0], heads=heads, feature="cls")
        case("dino mean of patches", "dino-vitb16", "vit_dino.pth", tok[:, 1:].mean(1), heads=heads, feature="mean")
        # MAPLE's hook: keys of the last block's attention input (block 11 of ViT-B).
        got = []

        def hook(module, inp, out):
            x = inp[0]
            b, t, c = x.shape
            qkv = module.qkv(x).reshape(b, t, 3, module.num_heads, c // module.num_heads).permute(2, 0, 3, 1, 4)
            got.append(qkv[1])

        hd = vit.blocks[depth - 1].attn.register_forward_hook(hook)
        vit(batch(pre_maple, imgs))
        hd.remove()
        k = got[0]  # (b, heads, tokens, hd)
        case("maple cls key", "maple-vitb16", "vit_dino.pth", k[:, :, 0, :].reshape(n, -1),
             heads=heads, feature=f"clskey:{depth - 1}")
        released = k.permute(0, 2, 3, 1)[..., 0, :].flatten(start_dim=1)
        case("maple released descriptor", "maple-vitb16-released", "vit_dino.pth", released,
             heads=heads, feature=f"keyfirst:{depth - 1}")

    # DINOv2 ViT-B/14 layout: 518 grid, layer scale; run at 224 (16x16 grid).
    v2 = perturb(VisionTransformer(img_size=518, patch_size=14, num_classes=0, init_values=1e-5,
                                   dynamic_img_size=True, **vc), 2)
    save_file({k: v.contiguous() for k, v in v2.state_dict().items()}, os.path.join(args.out, "vit_dinov2.safetensors"))
    pre_v2 = T.Compose([T.Resize(256, interpolation=T.InterpolationMode.BICUBIC), T.CenterCrop(224),
                        T.ToTensor(), T.Normalize(**IMAGENET)])
    with torch.no_grad():
        x = batch(pre_v2, imgs)
        case("dinov2 cls, timm position resize", "dinov2-vitb14", "vit_dinov2.safetensors",
             v2.forward_features(x)[:, 0], heads=heads, feature="cls", pos_resize="timm")
        # The DINOv2 hub model's interpolate_pos_encoding (bicubic, no antialias, offset 0.1),
        # fed to a timm model at a fixed 16x16 grid.
        dim = vc["embed_dim"]
        pe = v2.pos_embed
        g = int(round((pe.shape[1] - 1) ** 0.5))
        grid = 224 // 14
        s = (grid + 0.1) / g
        patch = F.interpolate(pe[:, 1:].reshape(1, g, g, dim).permute(0, 3, 1, 2), scale_factor=(s, s),
                              mode="bicubic", antialias=False)
        hub_pe = torch.cat([pe[:, :1], patch.permute(0, 2, 3, 1).reshape(1, -1, dim)], 1)
        fixed = VisionTransformer(img_size=224, patch_size=14, num_classes=0, init_values=1e-5, **vc).eval()
        sd = v2.state_dict()
        sd["pos_embed"] = hub_pe
        fixed.load_state_dict(sd)
        case("dinov2 cls, DINOv2 hub position resize", "dinov2-vitb14", "vit_dinov2.safetensors",
             fixed.forward_features(x)[:, 0], heads=heads, feature="cls", pos_resize="dinov2")

    # CLIP ViT-B/16 image tower, open_clip layout, OpenAI's QuickGELU; the whole CLIP state dict
    # (text tower included) is saved, as open_clip and OpenAI files hold it.
    if args.full:
        vcfg = open_clip.model.CLIPVisionCfg(layers=12, width=768, head_width=64, patch_size=16, image_size=224)
        tcfg = open_clip.model.CLIPTextCfg(context_length=77, vocab_size=49408, width=512, heads=8, layers=12)
        embed, cheads = 512, 12
    else:
        vcfg = open_clip.model.CLIPVisionCfg(layers=2, width=32, head_width=16, patch_size=16, image_size=224)
        tcfg = open_clip.model.CLIPTextCfg(context_length=8, vocab_size=64, width=16, heads=2, layers=1)
        embed, cheads = 16, 2
    clip = perturb(open_clip.model.CLIP(embed_dim=embed, vision_cfg=vcfg, text_cfg=tcfg, quick_gelu=True), 3)
    torch.save(clip.state_dict(), os.path.join(args.out, "clip.pt"))
    pre_clip = open_clip.transform.image_transform(224, is_train=False, mean=open_clip.constants.OPENAI_DATASET_MEAN,
                                                   std=open_clip.constants.OPENAI_DATASET_STD)
    with torch.no_grad():
        case("clip image embedding", "clip-vitb16", "clip.pt", clip.encode_image(batch(pre_clip, imgs)),
             heads=cheads, feature="cls")

    # R3M: torchvision bottleneck ResNet wrapped as R3M saves it ({"r3m": {"module.convnet.*"}} with
    # its language head beside it); the harness transform, x255, then R3M's /255 and Normalize.
    if args.full:
        rn = torchvision.models.resnet50()
    else:
        rn = torchvision.models.resnet.ResNet(torchvision.models.resnet.Bottleneck, [1, 1, 1, 1])
        rn.inplanes = 8
        rn.conv1 = torch.nn.Conv2d(3, 8, kernel_size=7, stride=2, padding=3, bias=False)
        rn.bn1 = torch.nn.BatchNorm2d(8)
        rn.layer1 = rn._make_layer(torchvision.models.resnet.Bottleneck, 4, 2)
        rn.layer2 = rn._make_layer(torchvision.models.resnet.Bottleneck, 8, 1, stride=2)
        rn.layer3 = rn._make_layer(torchvision.models.resnet.Bottleneck, 8, 1, stride=2)
        rn.layer4 = rn._make_layer(torchvision.models.resnet.Bottleneck, 16, 1, stride=2)
    rn.fc = torch.nn.Identity()
    perturb(rn, 4)
    harness = T.Compose([T.Resize(256), T.CenterCrop(224), T.ToTensor()])
    norm = T.Normalize(**IMAGENET)
    calibrate(rn, norm(batch(harness, frames(4, 240, 240))))
    sd = {"module.convnet." + k: v for k, v in rn.state_dict().items()}
    sd["module.lang_enc.proj.weight"] = torch.randn(4, 4)
    torch.save({"r3m": sd}, os.path.join(args.out, "r3m.pt"))
    with torch.no_grad():
        x = batch(harness, imgs) * 255.0
        x = norm(x.float() / 255.0)
        case("r3m resnet", "r3m-resnet50", "r3m.pt", rn(x), feature="pool")

    manifest = dict(frames=dict(n=n, height=h, width=w), cases=cases)
    if not args.full:
        manifest["resample"] = resample_cases()
    with open(os.path.join(args.out, "manifest.json"), "w") as f:
        json.dump(manifest, f)
    print(f"wrote {len(cases)} cases to {args.out}")


def resample_cases():
    """PIL 8-bit resizes (down and up, both filters) and torch float interpolations."""
    out = []
    src = frames(1, 48, 64)[0]
    for (oh, ow) in [(17, 23), (41, 53), (48, 31)]:
        for name, flt in [("bilinear", Image.BILINEAR), ("bicubic", Image.BICUBIC)]:
            r = np.asarray(Image.fromarray(src).resize((ow, oh), flt))
            out.append(dict(kind="pil", filter=name, h=48, w=64, out_h=oh, out_w=ow, data=r.reshape(-1).tolist()))
    g = torch.Generator().manual_seed(5)
    planes = torch.randn(1, 3, 9, 9, generator=g)
    for (o, mode) in [(4, "aa"), (13, "aa"), (4, "scale"), (13, "scale")]:
        if mode == "aa":
            r = F.interpolate(planes, size=(o, o), mode="bicubic", antialias=True)
            sf = None
        else:
            sf = (o + 0.1) / 9
            r = F.interpolate(planes, scale_factor=(sf, sf), mode="bicubic", antialias=False)
        out.append(dict(kind="torch", mode=mode, scale=sf, c=3, h=9, w=9, out_h=o, out_w=o,
                        src=planes.reshape(-1).tolist(), data=r.reshape(-1).tolist()))
    return out


if __name__ == "__main__":
    main()
