"""A researcher's own encoder under the protocol: a Python callable given to dexforge.eval.run, a
factory named in a spec file (run from Python and from the CLI), and the batched rollouts. The
results record the encoder's id; the same encoder gives the same results every way; a torch
network scores as the same network does as a native encoder."""
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import dexforge
import dexforge.eval
from conftest import outcome, short_run

TASK = "relocate"
VIEW = dexforge.spec(TASK)["cameras"][0]
SIZE = 32

# A small encoder of the kind a user writes: 4 x 4 average pooling of the frame, flattened.
ENCODER_SOURCE = '''
import numpy as np


class Pooled:
    def __init__(self, cells=4, scale=1.0):
        self.cells, self.scale = cells, scale
        self.id = f"pooled-{cells}x{cells}-scale{scale}"

    def __call__(self, frames):
        n, h, w, _ = frames.shape
        c = self.cells
        x = frames.astype(np.float32).reshape(n, c, h // c, c, w // c, 3).mean(axis=(2, 4))
        return (self.scale * x / 255.0).reshape(n, -1)


def make(cells=4, scale=1.0):
    return Pooled(cells, scale)
'''


@pytest.fixture()
def module_dir(tmp_path):
    d = tmp_path / "mods"
    d.mkdir()
    (d / "own_encoder_mod.py").write_text(ENCODER_SOURCE)
    sys.path.insert(0, str(d))
    yield d
    sys.path.remove(str(d))
    sys.modules.pop("own_encoder_mod", None)


def spec(encoders):
    return {
        "tasks": [TASK],
        "views": [VIEW],
        "encoders": encoders,
        **short_run(),
        "render": {"quality": "fast", "size": SIZE},
    }


def test_a_callable_is_scored_and_its_id_recorded(tmp_path, module_dir):
    import own_encoder_mod

    enc = own_encoder_mod.make()
    report = dexforge.eval.run(spec([]), tmp_path / "out", encoders={"mine": enc})
    evals = report["evaluations"]
    assert [e["step"] for e in evals] == [10, 20]
    assert all(e["encoder"] == "mine" and e["encoder_id"] == enc.id for e in evals)
    assert all(e["render"] == "fast" for e in evals)
    key = (tmp_path / "out" / "features" / TASK / "mine" / VIEW / "key.json").read_text()
    assert enc.id in key
    # Resumed with the same encoder: nothing to do, the same report.
    again = dexforge.eval.run(spec([]), tmp_path / "out", encoders={"mine": enc})
    assert outcome(again) == outcome(report)
    # An id given with the callable overrides its attribute; a folder whose evaluations were
    # made with another id refuses it.
    with pytest.raises(RuntimeError, match="encoder id 'pooled-4x4-scale1.0', this encoder's id is 'other-weights'"):
        dexforge.eval.run(spec([]), tmp_path / "out", encoders={"mine": (enc, "other-weights")})
    # Named in the spec but not given: a clear error before anything runs.
    with pytest.raises(RuntimeError, match="supplied by the caller"):
        dexforge.eval.run(spec([{"name": "mine", "supplied": True}]), tmp_path / "none")
    with pytest.raises(ValueError, match="needs an id"):
        dexforge.eval.run(spec([]), tmp_path / "noid", encoders={"mine": lambda f: f.reshape(len(f), -1)})
    # A feature that is not finite is refused at the demonstration frame that gave it.
    def nan_after_ten(frames, seen=[0]):
        out = enc(frames)
        first = seen[0]
        seen[0] += len(frames)
        if first + len(frames) > 10:
            out[max(0, 10 - first):, 0] = np.inf
        return out

    nan_after_ten.id, nan_after_ten.dim = "inf-after-ten", enc.dim if hasattr(enc, "dim") else 48
    with pytest.raises(RuntimeError, match="non-finite feature \\(inf, value 0 of 48\\) for step 10 of demonstration 0"):
        dexforge.eval.run(spec([]), tmp_path / "inf", encoders={"mine": nan_after_ten})
    # A callable answering the wrong shape is named.
    with pytest.raises(RuntimeError, match="Python encoder returned shape"):
        bad = lambda f: np.zeros((len(f) + 1, 3))  # noqa: E731
        bad.id = "bad"
        bad.dim = 3
        dexforge.eval.run(spec([]), tmp_path / "bad", encoders={"mine": bad})


def test_a_factory_in_a_spec_file_runs_from_python_and_the_cli(tmp_path, module_dir, dexforge_bin):
    import own_encoder_mod

    supplied = dexforge.eval.run(spec([]), tmp_path / "supplied", encoders={"mine": own_encoder_mod.make(scale=2.0)})
    # The same encoder built by its factory, from a spec file beside the module.
    text = textwrap.dedent(f"""
        tasks = ["{TASK}"]
        views = ["{VIEW}"]
        seeds = [0]
        train_steps = 20
        eval_every = 10
        rollouts = 2
        horizon = 10
        [demos]
        n = 1
        [render]
        quality = "fast"
        size = {SIZE}
        [[encoders]]
        name = "mine"
        python = "own_encoder_mod:make"
        kwargs = {{ scale = 2.0 }}
    """)
    path = module_dir / "own.toml"
    path.write_text(text)
    from_python = dexforge.eval.run(path, tmp_path / "python")
    assert outcome(from_python) == outcome(supplied)
    env = {**os.environ, "DEXFORGE_PYTHON": sys.executable}
    env.pop("PYTHONPATH", None)
    cli = subprocess.run([dexforge_bin, "eval", "run", str(path), "--out", str(tmp_path / "cli")],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert cli.returncode == 0, cli.stderr
    assert "| mine |" in cli.stdout
    logged = [json.loads(line) for line in (tmp_path / "cli" / "evaluations.jsonl").read_text().splitlines()]
    assert [{k: v for k, v in e.items() if k != "seconds"} for e in logged] == outcome(supplied)
    # A factory that cannot be imported is named, through the CLI too.
    path.write_text(text.replace("own_encoder_mod:make", "no_such_module:make"))
    cli = subprocess.run([dexforge_bin, "eval", "run", str(path), "--out", str(tmp_path / "cli2")],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert cli.returncode != 0 and "cannot import 'no_such_module'" in cli.stderr, cli.stderr
    with pytest.raises(ValueError, match="is not"):
        dexforge.eval.run(spec([{"name": "mine", "python": "no colon"}]), tmp_path / "bad")


def test_rollouts_take_a_callable_encoder(module_dir):
    import own_encoder_mod

    enc = own_encoder_mod.make()
    seen = []

    def policy(features, proprio):
        seen.append(features.shape[1])
        return np.zeros((features.shape[0], dexforge.spec(TASK)["action_dim"]), dtype=np.float32)

    out = dexforge.eval.rollouts(TASK, policy, n=2, encoder=enc, view=VIEW, size=SIZE, quality="fast", horizon=3)
    assert len(out["success"]) == 2 and set(seen) == {4 * 4 * 3}


def test_a_torch_encoder_scores_as_the_same_network_natively(tmp_path):
    torch = pytest.importorskip("torch", reason="the reference environment has torch (scripts/refvenv.sh)")
    from PIL import Image

    torch.manual_seed(0)
    width, heads, depth, patch = 32, 2, 2, 16

    class Block(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.norm1 = torch.nn.LayerNorm(width, eps=1e-6)
            self.attn = torch.nn.Module()
            self.attn.qkv = torch.nn.Linear(width, 3 * width)
            self.attn.proj = torch.nn.Linear(width, width)
            self.norm2 = torch.nn.LayerNorm(width, eps=1e-6)
            self.mlp = torch.nn.Module()
            self.mlp.fc1 = torch.nn.Linear(width, 4 * width)
            self.mlp.fc2 = torch.nn.Linear(4 * width, width)

        def forward(self, x):
            n, t, _ = x.shape
            q, k, v = self.attn.qkv(self.norm1(x)).reshape(n, t, 3, heads, width // heads).permute(2, 0, 3, 1, 4)
            a = torch.nn.functional.scaled_dot_product_attention(q, k, v)
            x = x + self.attn.proj(a.transpose(1, 2).reshape(n, t, width))
            return x + self.mlp.fc2(torch.nn.functional.gelu(self.mlp.fc1(self.norm2(x))))

    class TinyVit(torch.nn.Module):
        """A ViT in timm's layout (the parameter names timm gives its VisionTransformer)."""

        def __init__(self):
            super().__init__()
            self.cls_token = torch.nn.Parameter(0.02 * torch.randn(1, 1, width))
            self.pos_embed = torch.nn.Parameter(0.02 * torch.randn(1, 1 + (224 // patch) ** 2, width))
            self.patch_embed = torch.nn.Module()
            self.patch_embed.proj = torch.nn.Conv2d(3, width, patch, patch)
            self.blocks = torch.nn.ModuleList(Block() for _ in range(depth))
            self.norm = torch.nn.LayerNorm(width, eps=1e-6)

        def forward(self, x):
            x = self.patch_embed.proj(x).flatten(2).transpose(1, 2)
            x = torch.cat([self.cls_token.expand(len(x), -1, -1), x], dim=1) + self.pos_embed
            for b in self.blocks:
                x = b(x)
            return self.norm(x)[:, 0]

    net = TinyVit().eval()
    weights = tmp_path / "tiny_vit.pth"
    torch.save(net.state_dict(), weights)
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)

    def encoder(frames):
        # The harness's transform of dino-vitb16: PIL bilinear resize 256, centre crop 224,
        # ImageNet normalisation.
        x = np.stack([np.asarray(Image.fromarray(f).resize((256, 256), Image.BILINEAR))[16:240, 16:240]
                      for f in frames])
        x = torch.from_numpy(x).permute(0, 3, 1, 2).float() / 255.0
        with torch.no_grad():
            return net((x - mean) / std).numpy()

    encoder.id = "tiny-vit-torch"
    encoder.dim = width
    base = spec([{"name": "dino-vitb16", "weights": str(weights), "heads": heads, "label": "native"}])
    native = dexforge.eval.run(base, tmp_path / "native")
    ours = dexforge.eval.run(spec([]), tmp_path / "torch", encoders={"mine": encoder})
    # The same demonstration features, to float32 rounding of two implementations.
    def features(out, label):
        return np.load(out / "features" / TASK / label / VIEW / "features.npy")

    a, b = features(tmp_path / "native", "native"), features(tmp_path / "torch", "mine")
    assert a.shape == b.shape and a.shape[1] == width
    np.testing.assert_allclose(b, a, rtol=1e-3, atol=1e-4)
    print(f"{len(a)} demonstration frames: max |torch - native| {np.abs(a - b).max():.1e}")
    # And the same outcomes: successes, steps and, to the features' rounding, the losses.
    for n, t in zip(native["evaluations"], ours["evaluations"]):
        print(f"step {n['step']}: native {n['successes']}/{n['rollouts']} loss {n['train_loss']:.6f}, "
              f"torch {t['successes']}/{t['rollouts']} loss {t['train_loss']:.6f}")
        assert (t["step"], t["successes"], t["mean_steps"]) == (n["step"], n["successes"], n["mean_steps"])
        assert t["train_loss"] == pytest.approx(n["train_loss"], rel=1e-3)
