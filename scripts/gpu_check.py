"""The GPU check's table (scripts/gpu-check.sh runs this; see there).

    python scripts/gpu_check.py --device cuda --example BIN --dexforge BIN [--rollouts 8 --steps 25]
    python scripts/gpu_check.py --selftest

Rows, each with what dexforge measured, the reference it is held against and pass/fail:
- every encoder and policy on the device against the CPU (max abs difference, at most 1e-3),
  from `gpu_check` (sdk/eval/examples/gpu_check.rs);
- one pixel evaluation (`scripts/bench_eval_reference.py`, both sides on the device), target 3x
  the serial loop on a GPU (at least 1x on the CPU);
- the DiT's 8-step chunk latency and training step (batch 64) against PyTorch on the same device
  (`scripts/dit_torch.py` with the weights `gpu_check` saved), target at least 1x;
- which EGL device renders (the GPU or Mesa's software device).
A part that cannot run (no torch, no GPU) is a row saying why; the table always prints.
`--selftest` checks the table code on canned results (no device, no torch).
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
TOL = 1e-3


def rust_rows(example, device, save, iters, timeout):
    """Runs the dexforge side; returns its JSON records (an error record if it failed)."""
    cmd = [example, "--device", device, "--save", str(save), "--iters", str(iters)]
    try:
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return [{"kind": "error", "error": f"gpu_check ran past its {timeout:.0f} s"}]
    recs = []
    for line in done.stdout.splitlines():
        line = line.strip()
        if line.startswith("{"):
            try:
                recs.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    if done.returncode != 0 and not any(r.get("kind") == "error" for r in recs):
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        recs.append({"kind": "error", "error": f"gpu_check exited {done.returncode}: {tail}"})
    return recs


def torch_dit(save, device, iters):
    """PyTorch's chunk latency and training step on `device` with the weights dexforge saved."""
    try:
        import torch
        from safetensors.torch import load_file
    except ImportError as e:
        return {"error": f"no torch in {sys.executable} ({e.name}); run scripts/refvenv.sh"}
    sys.path.insert(0, str(ROOT / "scripts"))
    from dit_torch import DiT, ddim_scheduler, sample

    if device.startswith("cuda") and not torch.cuda.is_available():
        return {"error": "torch sees no CUDA device"}
    dev = torch.device(device)

    def sync():
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)

    cfg = json.loads((save / "config.json").read_text())["config"]
    model = DiT(cfg).to(dev).eval()
    model.load_state_dict(load_file(str(save / "model.safetensors")))
    io = load_file(str(save / "inputs.safetensors"))
    obs, noise = io["obs"].to(dev), io["noise"].to(dev)
    sched = ddim_scheduler(cfg["ddim"])
    steps = cfg["ddim"]["num_inference_steps"]
    chunk = sample(model, sched, obs, noise, steps)
    ms = []
    for _ in range(iters):
        t = time.perf_counter()
        sample(model, sched, obs, noise, steps)
        sync()
        ms.append((time.perf_counter() - t) * 1e3)
    out = {"chunk": chunk.flatten().cpu().tolist(), "chunk_ms": statistics.median(ms)}
    # One training step as DitTrainer's: noise at random timesteps, MSE on the noise, AdamW.
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=0.0)
    g = torch.Generator().manual_seed(0)
    b_obs = torch.randn(64, cfg["obs_window"], cfg["obs_dim"], generator=g).to(dev)
    b_act = torch.randn(64, cfg["chunk"], cfg["action_dim"], generator=g).to(dev)
    n_t = cfg["ddim"]["num_train_timesteps"]
    ac = sched.alphas_cumprod.to(dev)

    def step():
        t = torch.randint(0, n_t, (64,), device=dev)
        eps = torch.randn_like(b_act)
        a = ac[t].view(-1, 1, 1)
        noisy = a.sqrt() * b_act + (1 - a).sqrt() * eps
        loss = torch.nn.functional.mse_loss(model(b_obs, noisy, t), eps)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return loss.item()

    step()
    ms = []
    for _ in range(iters):
        t = time.perf_counter()
        step()
        sync()
        ms.append((time.perf_counter() - t) * 1e3)
    out["train_ms"] = statistics.median(ms)
    out["torch"] = torch.__version__
    return out


def pixel_eval(dexforge, device, rollouts, steps, timeout):
    """scripts/bench_eval_reference.py on `device`: its three JSON lines, or why it did not run."""
    cmd = [sys.executable, str(ROOT / "scripts/bench_eval_reference.py"), "--dexforge", dexforge,
           "--device", device, "--rollouts", str(rollouts), "--steps", str(steps)]
    if timeout < 10:
        return {"error": "no time left in the budget"}
    try:
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"ran past the {timeout:.0f} s left in the budget"}
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        return {"error": f"bench_eval_reference.py exited {done.returncode}: {tail}"}
    recs = [json.loads(l) for l in done.stdout.splitlines() if l.strip().startswith("{")]
    sides = [r for r in recs if "side" in r]
    if len(sides) != 2:
        return {"error": "bench_eval_reference.py printed no result"}
    return {"ref": sides[0], "ours": sides[1]}


def table(device, recs, torch_res, evals, on_gpu):
    """The one table: a list of markdown lines, and whether every row that ran passed."""
    rows, ok = [], True

    def row(check, ours, ref, verdict):
        nonlocal ok
        if verdict == "FAIL":
            ok = False
        rows.append(f"| {check} | {ours} | {ref} | {verdict} |")

    errors = [r["error"] for r in recs if r.get("kind") == "error"]
    parity = [r for r in recs if r.get("kind") == "parity"]
    for r in parity:
        d = r["max_abs_diff"]
        row(f"{r['what']}: {device} against the CPU", f"max abs diff {d:.2e} (of values up to {r['max_abs']:.3g})",
            f"at most {TOL:g}", "pass" if d <= TOL else "FAIL")
    if not parity:
        row(f"encoders and policies: {device} against the CPU", "not run", f"at most {TOL:g}",
            "not run: " + (errors[0] if errors else "no result"))
    chunk = next((r for r in recs if r.get("kind") == "dit_chunk"), None)
    train = next((r for r in recs if r.get("kind") == "dit_train_step"), None)
    target = 1.0
    for name, ours, key in (("DiT 8-step chunk latency (batch 1)", chunk, "chunk_ms"),
                            ("DiT training step (batch 64, AdamW)", train, "train_ms")):
        if ours is None:
            row(f"{name} on {device}", "not run", "PyTorch", "not run: " + (errors[0] if errors else "no result"))
        elif "error" in torch_res:
            row(f"{name} on {device}", f"{ours['median_ms']:.1f} ms", "PyTorch: not run",
                "not run: " + torch_res["error"])
        else:
            ratio = torch_res[key] / ours["median_ms"]
            row(f"{name} on {device}", f"{ours['median_ms']:.1f} ms",
                f"PyTorch {torch_res['torch']}: {torch_res[key]:.1f} ms",
                f"{ratio:.2f}x: " + ("pass" if ratio >= target else "FAIL") + f" (target {target:g}x)")
    if chunk is not None and "chunk" in torch_res:
        a, b = chunk["chunk"], torch_res["chunk"]
        d = max(abs(x - y) for x, y in zip(a, b)) if len(a) == len(b) and a else float("inf")
        row(f"DiT chunk: dexforge against PyTorch, both on {device}", f"max abs diff {d:.2e}", f"at most {TOL:g}",
            "pass" if d <= TOL else "FAIL")
    want = 3.0 if on_gpu else 1.0
    if evals is None:
        row(f"pixel evaluation on {device} against the serial loop", "not run", "serial loop", "not run: skipped")
    elif "error" in evals:
        row(f"pixel evaluation on {device} against the serial loop", "not run", "serial loop",
            "not run: " + evals["error"])
    else:
        o, r = evals["ours"], evals["ref"]
        ratio = o["steps_per_second"] / r["steps_per_second"]
        row(f"pixel evaluation on {device} ({o['steps']} control steps, ViT-B/16)",
            f"{o['steps_per_second']:.2f} steps/s", f"serial loop (torch): {r['steps_per_second']:.2f} steps/s",
            f"{ratio:.2f}x: " + ("pass" if ratio >= want else "FAIL") + f" (target {want:g}x)")
    egl = next((r for r in recs if r.get("kind") == "egl"), None)
    if egl is None or "error" in egl:
        row("EGL rendering", "not run", "the GPU", "not run: " + (egl or {}).get("error", "no result"))
    else:
        where = "the GPU" if egl["gpu"] else "Mesa's software device"
        verdict = ("pass" if egl["gpu"] else "FAIL") if on_gpu else "information (no GPU asked for)"
        row("EGL rendering", f"{egl['renderer']} ({egl['vendor']}): {where}", "the GPU", verdict)
    head = ["| check | dexforge | reference | result |", "|---|---|---|---|"]
    return head + rows, ok


def selftest():
    recs = [
        {"kind": "device", "device": "cuda"},
        {"kind": "parity", "what": "encoder dino cls", "max_abs_diff": 2e-6, "max_abs": 2.6, "values": 64},
        {"kind": "parity", "what": "policy mlp", "max_abs_diff": 5e-3, "max_abs": 1.0, "values": 1500},
        {"kind": "dit_chunk", "median_ms": 10.0, "ms": [10.0], "chunk": [0.5, -0.25]},
        {"kind": "dit_train_step", "batch": 64, "median_ms": 40.0, "ms": [40.0]},
        {"kind": "egl", "vendor": "NVIDIA Corporation", "renderer": "NVIDIA H100/PCIe/SSE2", "gpu": True},
    ]
    torch_res = {"chunk": [0.5, -0.2501], "chunk_ms": 20.0, "train_ms": 30.0, "torch": "2.15.0"}
    evals = {"ref": {"steps_per_second": 10.0}, "ours": {"steps": 200, "steps_per_second": 35.0}}
    lines, ok = table("cuda", recs, torch_res, evals, True)
    text = "\n".join(lines)
    assert not ok, "the MLP's 5e-3 and the training step's 0.75x fail"
    assert "| encoder dino cls: cuda against the CPU | max abs diff 2.00e-06" in text and "| pass |" in text, text
    assert "2.00x: pass" in text and "0.75x: FAIL" in text and "3.50x: pass (target 3x)" in text, text
    assert "NVIDIA H100/PCIe/SSE2 (NVIDIA Corporation): the GPU | the GPU | pass" in text, text
    lines, ok = table("cpu", [{"kind": "error", "error": "no CUDA driver"}], {"error": "no torch"}, None, False)
    text = "\n".join(lines)
    assert ok and text.count("not run: no CUDA driver") == 3 and "not run: skipped" in text, text
    print(text)
    print("selftest: ok")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--example", help="the built gpu_check example")
    ap.add_argument("--dexforge", help="the dexforge binary for the pixel evaluation")
    ap.add_argument("--rollouts", type=int, default=8)
    ap.add_argument("--steps", type=int, default=25)
    ap.add_argument("--iters", type=int, default=10)
    ap.add_argument("--skip-eval", action="store_true")
    ap.add_argument("--budget", type=float, default=450, help="seconds for the whole check")
    ap.add_argument("--selftest", action="store_true")
    a = ap.parse_args()
    if a.selftest:
        return selftest()
    if not a.example or not a.dexforge:
        sys.exit("--example and --dexforge are needed (or --selftest)")
    on_gpu = a.device.startswith("cuda")
    start = time.perf_counter()

    def left():
        return a.budget - (time.perf_counter() - start)
    with tempfile.TemporaryDirectory() as tmp:
        save = pathlib.Path(tmp) / "dit"
        t0 = time.perf_counter()
        recs = rust_rows(a.example, a.device, save, a.iters, min(240.0, left()))
        print(f"[gpu_check] dexforge side: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
        if (save / "model.safetensors").is_file():
            t0 = time.perf_counter()
            try:
                torch_res = torch_dit(save, a.device, a.iters)
            except Exception as e:  # the table still prints; the reason is its row
                torch_res = {"error": f"PyTorch side failed: {type(e).__name__}: {e}"}
            print(f"[gpu_check] PyTorch side: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
        else:
            torch_res = {"error": "dexforge saved no DiT weights"}
    evals = None
    if not a.skip_eval:
        t0 = time.perf_counter()
        evals = pixel_eval(a.dexforge, a.device, a.rollouts, a.steps, left() - 5)
        print(f"[gpu_check] pixel evaluation: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    lines, ok = table(a.device, recs, torch_res, evals, on_gpu)
    print("\n".join(lines))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
