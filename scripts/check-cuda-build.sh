#!/usr/bin/env bash
# Builds `cargo build --release -p dexforge --features cuda` on any Linux x86_64 machine, with or
# without a GPU, from the CUDA 13.0 toolkit's PyPI wheels (nvcc, its headers, libdevice, the CUDA
# runtime): nothing is installed system wide and no nvidia-smi is asked. The wheels go to
# .dexforge/cuda-13 (fetched once), the build to target-cuda/ (scripts/cuda-env.sh says how and
# why). The CUDA driver (libcuda), cuBLAS, cuRAND and NVRTC are not linked but loaded when the
# first CUDA device is opened, so the binary starts on a machine without a GPU and refuses a
# `device = "cuda"` spec there, saying why. The script checks both at the end, and runs the
# CUDA build's tests of that refusal.
#
#   bash scripts/check-cuda-build.sh            # build, then the two checks
#   DEXFORGE_CUDA=/elsewhere bash scripts/...   # the wheels' folder
#   CUDA_COMPUTE_CAP=90 bash scripts/...        # PTX for sm_90 (default 80)
#
# Not run by CI (about 30 minutes on 2 shared cores from nothing; CI's budget
# holds the test suite): a documented command, CONTRIBUTING.md.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
say() { printf '[check-cuda-build] %s\n' "$*"; }
die() {
    printf '[check-cuda-build] error: %s\n' "$*" >&2
    exit 1
}
ls .dexforge/mujoco-*/lib/libmujoco.so* > /dev/null 2>&1 ||
    die "no libmujoco under .dexforge (the build links it): run bash scripts/setup.sh first"
# shellcheck source=scripts/cuda-env.sh
source "$ROOT/scripts/cuda-env.sh"

# The patch rewrites Cargo.lock's cudarc entry; the committed one comes back.
LOCK_BACKUP=$(mktemp)
cp Cargo.lock "$LOCK_BACKUP"
trap 'cp "$LOCK_BACKUP" Cargo.lock; rm -f "$LOCK_BACKUP"' EXIT
say "cargo build --release -p dexforge --features cuda (target $CARGO_TARGET_DIR)"
start=$(date +%s)
cargo build --release -p dexforge --features cuda "${CUDA_CARGO_ARGS[@]}" || die "the CUDA build failed"
say "built in $(($(date +%s) - start)) s: $CARGO_TARGET_DIR/release/dexforge"

# The driver is not a link-time dependency, and without a GPU a CUDA spec is refused up front.
BIN="$CARGO_TARGET_DIR/release/dexforge"
needed=$(readelf -d "$BIN" | awk '/NEEDED/ { gsub(/[][]/, "", $5); printf "%s ", $5 }')
say "shared libraries the binary needs at start: $needed"
case " $needed " in
*" libcuda.so"* | *" libcudart"* | *" libcublas"* | *" libcurand"* | *" libnvrtc"*)
    die "the binary links a CUDA library that should be loaded at run time" ;;
esac
# `eval report` reads the spec first (where the refusal is) and trains nothing.
spec=$(mktemp -d)
printf 'tasks = ["door"]\ndevice = "cuda"\n[[encoders]]\nname = "state"\n' > "$spec/spec.toml"
out=$("$BIN" eval report "$spec" 2>&1) || true
rm -rf "$spec"
case "$out" in
*panicked*) die "the CUDA spec was not refused cleanly: $out" ;;
*"device\` is 'cuda', but"*) say "a CUDA spec on this machine, refused up front: $out" ;;
*evaluations.jsonl*) say "this machine has a usable GPU: the CUDA spec was accepted" ;;
*) die "unexpected answer to a CUDA spec: $out" ;;
esac
# The CUDA build's own tests of the probe and of the refusal.
cargo test --release -p dexforge-eval --features cuda "${CUDA_CARGO_ARGS[@]}" --lib cuda ||
    die "the probe's tests failed in the CUDA build"
cargo test --release -p dexforge-eval --features cuda "${CUDA_CARGO_ARGS[@]}" --test protocol \
    the_device_is_the_cpu_unless_named_and_is_checked || die "the refusal's test failed in the CUDA build"
say "ok"
