#!/usr/bin/env bash
# The GPU check of BENCHMARKS.md ("GPU check"): on a machine with one NVIDIA GPU (driver 580 or
# newer), in under 8 minutes once built, prints one table:
# - every encoder of the committed fixtures and both policies (MLP, the paper's DiT) on the GPU
#   against the CPU: max abs difference, at most 1e-3;
# - one pixel evaluation (scripts/bench_eval_reference.py, ViT-B/16) against the serial loop with
#   torch on the GPU: target 3x;
# - the DiT's chunk latency and training step (batch 64) against PyTorch on the same GPU;
# - whether EGL rendering runs on the GPU.
#
#   bash scripts/gpu-check.sh [--python PY] [--no-build] [--dry-run]
#
# PY is the reference environment's interpreter (default .dexforge/refvenv/bin/python, made by
# scripts/refvenv.sh: torch with CUDA 13, timm, gymnasium-robotics, diffusers); without torch
# the reference rows say so. The build (scripts/cuda-env.sh: the CUDA 13.0 wheels, target-cuda/)
# comes first unless --no-build; it is not part of the 8 minutes. cuBLAS, cuRAND and NVRTC,
# which the build loads at run time, are taken from PY's CUDA wheels, /usr/local/cuda, or
# fetched into .dexforge/cuda-13.
# --dry-run: the same programs and table with `--device cpu` on both sides and a 2 x 3-step
# evaluation, on any machine (what can be checked without a GPU).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
say() { printf '[gpu-check] %s\n' "$*" >&2; }
die() {
    printf '[gpu-check] error: %s\n' "$*" >&2
    exit 1
}

PY="$ROOT/.dexforge/refvenv/bin/python"
BUILD=1
DRY=0
while [ $# -gt 0 ]; do
    case "$1" in
    --python) PY=$2; shift 2 ;;
    --no-build) BUILD=0; shift ;;
    --dry-run) DRY=1; shift ;;
    *) die "unknown argument '$1' (--python PY, --no-build, --dry-run)" ;;
    esac
done
if [ ! -x "$PY" ]; then
    say "no reference environment at $PY (scripts/refvenv.sh makes it): the PyTorch rows will say so"
    PY=$(command -v python3)
fi

# shellcheck source=scripts/cuda-env.sh
source "$ROOT/scripts/cuda-env.sh"
BIN="$CARGO_TARGET_DIR/release"
if [ "$BUILD" = 1 ]; then
    LOCK_BACKUP=$(mktemp)
    cp Cargo.lock "$LOCK_BACKUP"
    trap 'cp "$LOCK_BACKUP" Cargo.lock; rm -f "$LOCK_BACKUP"' EXIT
    say "building dexforge and the gpu_check example with --features cuda"
    cargo build --release -p dexforge --features cuda "${CUDA_CARGO_ARGS[@]}" || die "the CUDA build failed"
    cargo build --release -p dexforge-eval --features cuda --example gpu_check "${CUDA_CARGO_ARGS[@]}" ||
        die "the gpu_check example did not build"
fi
[ -x "$BIN/dexforge" ] && [ -x "$BIN/examples/gpu_check" ] ||
    die "no CUDA build in $BIN (run without --no-build, or scripts/check-cuda-build.sh)"

if [ "$DRY" = 1 ]; then
    DEVICE=cpu
    EXTRA=(--rollouts 2 --steps 3 --iters 1)
else
    DEVICE=cuda
    EXTRA=(--rollouts 8 --steps 25 --iters 10)
    # The libraries loaded at run time: PY's CUDA 13 wheels (torch's), a system toolkit, or ours.
    have_cublas() {
        local d
        for d in $(printf '%s' "${LD_LIBRARY_PATH:-}" | tr ':' ' '); do
            [ -e "$d/libcublas.so.13" ] && return 0
        done
        return 1
    }
    wheels=$("$PY" -c 'import nvidia, os; print(os.path.join(list(nvidia.__path__)[0], "cu13", "lib"))' 2>/dev/null || true)
    for d in "$wheels" /usr/local/cuda/lib64; do
        have_cublas || { [ -n "$d" ] && [ -e "$d/libcublas.so.13" ] && export LD_LIBRARY_PATH="$d${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"; } || true
    done
    if ! have_cublas; then
        say "fetching cuBLAS, cuRAND and NVRTC (CUDA 13.0) into $CUDA_SITE"
        python3 -m pip install --quiet --disable-pip-version-check --no-deps --target "$CUDA_SITE" \
            "nvidia-cublas==13.0.*" "nvidia-curand==10.4.0.*" "nvidia-cuda-nvrtc==13.0.*" ||
            die "no cuBLAS 13 on LD_LIBRARY_PATH and pip could not fetch it"
        export LD_LIBRARY_PATH="$TOOLKIT/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    fi
fi
say "device $DEVICE; reference interpreter $PY"
start=$(date +%s)
# Each part has its share of 450 s and the table always prints; 470 s is the last resort, for the
# table is due within 8 minutes of the start.
timeout 470 "$PY" scripts/gpu_check.py --device "$DEVICE" --example "$BIN/examples/gpu_check" \
    --dexforge "$BIN/dexforge" --budget 450 "${EXTRA[@]}" && rc=0 || rc=$?
say "$(($(date +%s) - start)) s; exit $rc (1: a row failed; 124: out of time)"
exit "$rc"
