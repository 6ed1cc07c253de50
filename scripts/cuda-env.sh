# Sourced by scripts/check-cuda-build.sh and scripts/gpu-check.sh: the CUDA 13.0 toolkit from
# PyPI's wheels (fetched once into $DEXFORGE_CUDA, default .dexforge/cuda-13), the environment
# candle-kernels (bindgen_cuda), cudarc and the linker read (the CUDA runtime linked
# statically), and a copy of cudarc that loads the CUDA driver at run time. Sets CUDA_CARGO_ARGS
# (the `--config` patch to pass to cargo) and CARGO_TARGET_DIR (default target-cuda/). Expects
# ROOT (the checkout) and the functions say/die.
#
# Why the copy: candle-core 0.9 asks cudarc for `dynamic-linking` (`-lcuda -lcublas -lcublasLt
# -lcurand -lnvrtc`), so the binary would not start without the driver, and cudarc refuses to
# combine that with `dynamic-loading`. In the copy (target-cuda/cudarc-loading/, from cargo's
# registry) `dynamic-linking` selects cudarc's own run-time loading instead; cargo builds with it
# through `--config patch.crates-io.cudarc.path=...`, which rewrites Cargo.lock's cudarc entry
# (the callers restore the committed file).
#
# Why CUDA 13.0: the CUDA 12 nvcc wheels (nvidia-cuda-nvcc-cu12) hold ptxas only; CUDA 13's
# (nvidia-cuda-nvcc) hold nvcc, and 13.0 is the oldest of them (needs driver 580 or newer to run
# the PTX; the reference environment's torch is a CUDA 13 build too).

CUDA_DIR=${DEXFORGE_CUDA:-$ROOT/.dexforge/cuda-13}
CUDA_SITE="$CUDA_DIR/site"
TOOLKIT="$CUDA_SITE/nvidia/cu13"
CUDA_WHEELS=(
    nvidia-cuda-nvcc==13.0.88
    nvidia-nvvm==13.0.88
    nvidia-cuda-crt==13.0.88
    nvidia-cuda-runtime==13.0.96
    nvidia-cuda-cccl==13.0.85
)

[ "$(uname -s)-$(uname -m)" = "Linux-x86_64" ] || die "the CUDA wheels are for Linux x86_64; this is $(uname -s)-$(uname -m)"

# 1. The toolkit's wheels (they merge into one tree, nvidia/cu13).
if [ ! -x "$TOOLKIT/bin/nvcc" ] || [ ! -f "$TOOLKIT/include/cuda.h" ]; then
    say "fetching ${CUDA_WHEELS[*]} into $CUDA_SITE"
    mkdir -p "$CUDA_DIR"
    python3 -m pip install --quiet --disable-pip-version-check --no-deps --target "$CUDA_SITE" "${CUDA_WHEELS[@]}" ||
        die "pip could not install the CUDA wheels into $CUDA_SITE (is PyPI reachable?)"
fi
[ -x "$TOOLKIT/bin/nvcc" ] || die "no nvcc at $TOOLKIT/bin/nvcc after installing the wheels"
[ -f "$TOOLKIT/include/cuda.h" ] || die "no cuda.h at $TOOLKIT/include"
[ -f "$TOOLKIT/nvvm/libdevice/libdevice.10.bc" ] || die "no libdevice at $TOOLKIT/nvvm/libdevice"
[ -f "$TOOLKIT/lib/libcudart.so.13" ] || die "no libcudart.so.13 at $TOOLKIT/lib"
[ -f "$TOOLKIT/lib/libcudart_static.a" ] || die "no libcudart_static.a at $TOOLKIT/lib"
# candle-kernels links the CUDA runtime (`-lcudart`, for its MoE kernels). Linked statically, as
# here, the binary needs no libcudart.so.13 at start: `-lcudart` finds this linker script first,
# which names the static runtime (it opens the driver at run time, as cudarc does).
CUDA_LINK_DIR="$CUDA_DIR/link"
mkdir -p "$CUDA_LINK_DIR"
printf 'INPUT(%s -lrt -lpthread -ldl)\n' "$TOOLKIT/lib/libcudart_static.a" > "$CUDA_LINK_DIR/libcudart.so"

# 2. The environment.
export CUDA_ROOT="$TOOLKIT" CUDA_PATH="$TOOLKIT" CUDA_HOME="$TOOLKIT"
export PATH="$TOOLKIT/bin:$PATH"
# PTX for sm_80 runs on A100, H100, H200 and newer (the driver compiles it for the GPU); no
# nvidia-smi is asked.
export CUDA_COMPUTE_CAP=${CUDA_COMPUTE_CAP:-80}
export CUDARC_CUDA_VERSION=13000
export LIBRARY_PATH="$CUDA_LINK_DIR${LIBRARY_PATH:+:$LIBRARY_PATH}"
export CARGO_TARGET_DIR=${CUDA_TARGET_DIR:-$ROOT/target-cuda}
# bindgen_cuda runs one nvcc per thread of this pool.
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-2}

# 3. cudarc, loading the driver at run time.
CUDARC_VERSION=$(awk '/^name = "cudarc"$/ { getline; v = $3; gsub(/"/, "", v); if (v ~ /^0\.19\./) print v }' "$ROOT/Cargo.lock")
[ -n "$CUDARC_VERSION" ] || die "Cargo.lock names no cudarc 0.19.x (candle-core's); has candle moved on?"
find_cudarc() {
    CUDARC_SRC=""
    for d in "${CARGO_HOME:-$HOME/.cargo}"/registry/src/*/cudarc-"$CUDARC_VERSION"; do
        [ -f "$d/build.rs" ] && CUDARC_SRC="$d"
    done
}
find_cudarc
if [ -z "$CUDARC_SRC" ]; then
    (cd "$ROOT" && cargo fetch --quiet) || die "cargo fetch failed"
    find_cudarc
fi
[ -n "$CUDARC_SRC" ] || die "cudarc $CUDARC_VERSION is not in cargo's registry after cargo fetch"
CUDARC_PATCHED="$CARGO_TARGET_DIR/cudarc-loading"
CUDARC_MARK="2 $CUDARC_SRC" # the first field: this script's way of patching
if [ ! -f "$CUDARC_PATCHED/.from" ] || [ "$(cat "$CUDARC_PATCHED/.from")" != "$CUDARC_MARK" ]; then
    rm -rf "$CUDARC_PATCHED"
    mkdir -p "$CARGO_TARGET_DIR"
    cp -r "$CUDARC_SRC" "$CUDARC_PATCHED"
    # `dynamic-linking` turns on the fallback that build.rs resolves to `dynamic-loading`, and
    # build.rs no longer sees it (so it neither links the libraries nor refuses the pair); the
    # name it sees instead is declared, so that cargo's cfg check stays quiet.
    grep -q '^dynamic-linking = \[\]$' "$CUDARC_PATCHED/Cargo.toml" ||
        die "cudarc $CUDARC_VERSION's Cargo.toml has no plain dynamic-linking feature to redirect"
    sed -i 's/^dynamic-linking = \[\]$/dynamic-linking = ["fallback-dynamic-loading"]\ndynamic-linking-not-used = []/' "$CUDARC_PATCHED/Cargo.toml"
    sed -i 's/feature = "dynamic-linking"/feature = "dynamic-linking-not-used"/g' "$CUDARC_PATCHED/build.rs"
    echo "$CUDARC_MARK" > "$CUDARC_PATCHED/.from"
fi
CUDA_CARGO_ARGS=(--config "patch.crates-io.cudarc.path = \"$CUDARC_PATCHED\"")
say "nvcc: $(nvcc --version | tail -1); CUDA_ROOT=$CUDA_ROOT; CUDA_COMPUTE_CAP=$CUDA_COMPUTE_CAP"
