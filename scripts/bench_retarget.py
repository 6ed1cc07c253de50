"""Retargeting speed and quality, dexforge against dex-retargeting 0.5.0, in one run.

Robot: the Allegro hand of ../shared/benchmarks/hands/allegro_hand/, with the
teleop/allegro_hand_right.yml config that ships inside the dex-retargeting wheel, used
unchanged by both. Input: retarget/bench/hand_motion.npy (1,200 frames, scripts/gen_hand_motion.py),
the same keypoints for both. Reports ms per frame (mean, p95) and the mean per-frame loss, the
loss computed the same way for both (dex-retargeting's robot model and formula:
mean over vectors of smoothL1(|robot vector - scaling * human vector|, huber_delta), on the joint
values each retargeter returns).

Needs a Python with dex-retargeting==0.5.0 (and torch, six, which its wheel does not declare):

    .dexforge/bench-venv/bin/python scripts/bench_retarget.py
"""
import json
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
HANDS = ROOT.parent / "shared" / "benchmarks" / "hands"


def smooth_l1(d, beta):
    return np.where(d < beta, 0.5 * d * d / beta, d - 0.5 * beta)


def main():
    import dex_retargeting
    from dex_retargeting.retargeting_config import RetargetingConfig

    config = pathlib.Path(dex_retargeting.__file__).parent / "configs" / "teleop" / "allegro_hand_right.yml"
    RetargetingConfig.set_default_urdf_dir(str(HANDS))
    cfg = RetargetingConfig.load_from_file(config)
    retargeting = cfg.build()
    opt = retargeting.optimizer
    kp_path = ROOT / "retarget" / "bench" / "hand_motion.npy"
    kp = np.load(kp_path)
    origin_idx, task_idx = opt.target_link_human_indices

    times, theirs = [], []
    for frame in kp:
        ref = frame[task_idx] - frame[origin_idx]
        t = time.perf_counter()
        q = retargeting.retarget(ref)
        times.append((time.perf_counter() - t) * 1e3)
        theirs.append(np.array(q))
    theirs = np.array(theirs)

    dexforge = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "target" / "release" / "dexforge")
    urdf = HANDS / cfg.urdf_path
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "ours.npy"
        run = subprocess.run([dexforge, "bench", "retarget", "--urdf", str(urdf), "--config", str(config),
                              "--input", str(kp_path), "--out", str(out)], check=True, capture_output=True, text=True)
        ours_timing = json.loads(run.stdout.strip().splitlines()[-1])
        ours = np.load(out)
        names = json.loads(out.with_suffix(".json").read_text())
    # Our joint order to theirs, by name.
    order = [names.index(n) for n in retargeting.joint_names]
    ours = ours[:, order]

    robot = opt.robot
    origin_links = [robot.get_link_index(n) for n in opt.origin_link_names]
    task_links = [robot.get_link_index(n) for n in opt.task_link_names]
    scaling, beta = opt.scaling, opt.huber_loss.beta

    alpha, lam = cfg.low_pass_alpha, opt.norm_delta

    def unfiltered(ys):
        # Both retargeters low-pass their output (y += alpha (q - y), first frame passed through);
        # inverting the filter recovers each frame's solution of the optimisation.
        qs = ys.copy()
        qs[1:] = ys[:-1] + (ys[1:] - ys[:-1]) / alpha
        return qs

    def fit(qs):
        out = []
        for q, frame in zip(qs, kp):
            full = np.zeros(robot.dof)
            full[opt.idx_pin2target] = q[opt.idx_pin2target] if q.shape[0] == robot.dof else q
            robot.compute_forward_kinematics(full)
            pos = lambda i: robot.get_link_pose(i)[:3, 3]
            vec = np.array([pos(t) - pos(o) for o, t in zip(origin_links, task_links)])
            ref = scaling * (frame[task_idx] - frame[origin_idx])
            out.append(smooth_l1(np.linalg.norm(vec - ref, axis=1), beta).mean())
        return np.array(out)

    def losses(ys):
        qs = unfiltered(ys)
        f = fit(qs)
        smooth = np.concatenate([[0.0], lam * np.sum((qs[1:] - qs[:-1]) ** 2, axis=1)])
        return float(f.mean()), float((f + smooth).mean()), float(fit(ys).mean())

    t = np.array(times)
    rows = [
        ("dex-retargeting 0.5.0 (NLopt SLSQP)", float(t.mean()), float(np.percentile(t, 95)), *losses(theirs)),
        ("dexforge (projected Gauss-Newton)", ours_timing["ms_mean"], ours_timing["ms_p95"], *losses(ours)),
    ]
    print(f"{len(kp)} frames, Allegro hand ({robot.dof} joints), config {config.name}")
    print("| retargeter | ms/frame mean | ms/frame p95 | Huber loss of the solve | "
          "loss + smoothness term | Huber loss of the filtered output |")
    print("|---|---|---|---|---|---|")
    for name, mean, p95, a, b, c in rows:
        print(f"| {name} | {mean:.3f} | {p95:.3f} | {a:.4e} | {b:.4e} | {c:.4e} |")
    print(f"speed-up: {rows[0][1] / rows[1][1]:.1f}x (mean); loss ratios dexforge/dex-retargeting: "
          f"solve {rows[1][3] / rows[0][3]:.3f}, with smoothness {rows[1][4] / rows[0][4]:.3f}, "
          f"filtered output {rows[1][5] / rows[0][5]:.3f}")


if __name__ == "__main__":
    main()
