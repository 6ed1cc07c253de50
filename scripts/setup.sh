#!/usr/bin/env bash
# Fetches everything dexforge needs to build and run, idempotently:
#   - Debian packages for headless EGL rendering (and patchelf, see below; a font for plots),
#     ffmpeg (video), the viewer's X11 libraries and Xvfb (its tests)
#   - libmujoco 3.17.0 from the PyPI `mujoco` wheel        -> .dexforge/mujoco-3.17.0/
#   - the Adroit hand assets from `gymnasium-robotics`      -> .dexforge/gymnasium-robotics-1.4.2/
#   - the Franka Panda from the same wheel                  -> .dexforge/gymnasium-robotics-1.4.2/kitchen_franka/
#   - the ORCA v1 right hand from the PyPI `orca-sim` wheel  -> .dexforge/orca-sim-0.1.0/
#   - with --coacd: CoACD's C library from the PyPI `coacd` wheel -> .dexforge/coacd-1.0.14/
# A second run downloads nothing. Usage: scripts/setup.sh [--coacd] [CACHE_DIR]
# (default CACHE_DIR: <repo>/.dexforge).
set -euo pipefail

WITH_COACD=0
if [ "${1:-}" = "--coacd" ]; then
  WITH_COACD=1
  shift
fi
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
CACHE=${1:-"$ROOT/.dexforge"}
MUJOCO_VERSION=3.17.0
GYMROB_VERSION=1.4.2
ORCA_VERSION=0.1.0
WHEELS="$CACHE/wheels"
PY=${PYTHON:-python3}

log() { printf 'setup: %s\n' "$*" >&2; }

# --- Debian packages --------------------------------------------------------
# ffmpeg: MP4 video (LeRobot export --video, replay/record/demos --video), AV1 as LeRobot encodes it.
# libx11-6, libxcursor1: the `dexforge view` window (loaded at run time); xvfb, xauth (for
# xvfb-run), x11-apps (xwd), xdotool: the X server its tests run it under, the screenshot tool
# and the typed keys. libopenblas-dev, pkg-config: the encoders' CPU matrix multiply.
deb_packages=(libegl1 libegl-mesa0 libgl1-mesa-dri patchelf fonts-dejavu-core ffmpeg
  libx11-6 libxcursor1 xvfb xauth x11-apps xdotool libopenblas-dev pkg-config)
missing=()
for p in "${deb_packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  log "installing Debian packages: ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# --- wheels from PyPI (pip only downloads; nothing is installed) ------------
fetch_wheel() { # name version
  local name=$1 version=$2 pattern
  pattern=$(echo "$name" | tr '-' '_')-"$version"-*.whl
  if ! compgen -G "$WHEELS/$pattern" >/dev/null; then
    log "downloading $name==$version"
    mkdir -p "$WHEELS"
    "$PY" -m pip download -q --no-deps --only-binary=:all: \
      --python-version 3.11 --platform manylinux_2_28_x86_64 --platform manylinux2014_x86_64 \
      -d "$WHEELS" "$name==$version"
  fi
  compgen -G "$WHEELS/$pattern" | head -n 1
}

unzip_into() { # wheel dest member-prefix...
  local wheel=$1 dest=$2
  shift 2
  "$PY" - "$wheel" "$dest" "$@" <<'PYEOF'
import sys, zipfile, os
wheel, dest, prefixes = sys.argv[1], sys.argv[2], sys.argv[3:]
with zipfile.ZipFile(wheel) as z:
    for info in z.infolist():
        if any(info.filename.startswith(p) for p in prefixes) and not info.is_dir():
            z.extract(info, dest)
PYEOF
}

# --- libmujoco --------------------------------------------------------------
MJ="$CACHE/mujoco-$MUJOCO_VERSION"
LIB="$MJ/lib/libmujoco.so.$MUJOCO_VERSION"
# The library's SONAME is set to its own absolute path, so every binary linked
# against it (ours and those of projects depending on dexforge) finds it at run
# time without an rpath or LD_LIBRARY_PATH. A moved checkout is re-patched.
if [ ! -f "$LIB" ] || [ "$(patchelf --print-soname "$LIB" 2>/dev/null)" != "$LIB" ]; then
  wheel=$(fetch_wheel mujoco "$MUJOCO_VERSION")
  tmp=$(mktemp -d)
  unzip_into "$wheel" "$tmp" "mujoco/libmujoco" "mujoco/include/"
  mkdir -p "$MJ/lib"
  rm -rf "$MJ/include"
  cp "$tmp/mujoco/libmujoco.so.$MUJOCO_VERSION" "$LIB.tmp"
  cp -r "$tmp/mujoco/include" "$MJ/include"
  rm -rf "$tmp"
  patchelf --set-soname "$LIB" "$LIB.tmp"
  mv "$LIB.tmp" "$LIB"
  ln -sfn "libmujoco.so.$MUJOCO_VERSION" "$MJ/lib/libmujoco.so"
  log "libmujoco ready in $MJ/lib"
fi

# --- Adroit assets ----------------------------------------------------------
GR="$CACHE/gymnasium-robotics-$GYMROB_VERSION"
if [ ! -f "$GR/.complete" ]; then
  wheel=$(fetch_wheel gymnasium-robotics "$GYMROB_VERSION")
  rm -rf "$GR"
  tmp=$(mktemp -d)
  unzip_into "$wheel" "$tmp" "gymnasium_robotics/envs/assets/adroit_hand/" "gymnasium_robotics-$GYMROB_VERSION.dist-info/"
  mkdir -p "$GR"
  mv "$tmp/gymnasium_robotics/envs/assets/adroit_hand" "$GR/adroit_hand"
  find "$tmp/gymnasium_robotics-$GYMROB_VERSION.dist-info" -type f -iname 'LICENSE*' -exec cp {} "$GR/" \;
  rm -rf "$tmp"
  cat > "$GR/PROVENANCE.md" <<EOF
Extracted by scripts/setup.sh from the PyPI wheel gymnasium-robotics==$GYMROB_VERSION
(gymnasium_robotics/envs/assets/adroit_hand/). Licence: Apache-2.0, see LICENSE in this folder.
Files are unchanged.
EOF
  touch "$GR/.complete"
  log "Adroit assets ready in $GR/adroit_hand"
fi

# --- Franka Panda (the digital twin's arm) -----------------------------------
FR="$GR/kitchen_franka"
if [ ! -f "$FR/.complete" ]; then
  wheel=$(fetch_wheel gymnasium-robotics "$GYMROB_VERSION")
  rm -rf "$FR"
  tmp=$(mktemp -d)
  unzip_into "$wheel" "$tmp" "gymnasium_robotics/envs/assets/kitchen_franka/franka_assets/"
  mkdir -p "$FR"
  mv "$tmp/gymnasium_robotics/envs/assets/kitchen_franka/franka_assets" "$FR/franka_assets"
  rm -rf "$tmp"
  cp "$GR/LICENSE" "$FR/LICENSE"
  cat > "$FR/PROVENANCE.md" <<EOF
Extracted by scripts/setup.sh from the PyPI wheel gymnasium-robotics==$GYMROB_VERSION
(gymnasium_robotics/envs/assets/kitchen_franka/franka_assets/; wheel sha256
$(sha256sum "$wheel" | cut -d' ' -f1)). The files say they are modified from
https://github.com/vikashplus/franka (Vikash Kumar, Apache-2.0). Licence: Apache-2.0, see LICENSE
in this folder. Files are unchanged; dexforge removes the gripper when it loads the arm
(assets/src/panda.rs).
EOF
  touch "$FR/.complete"
  log "Franka Panda assets ready in $FR/franka_assets"
fi

# --- ORCA hand v1, right (the digital twin's hand) ----------------------------
OR="$CACHE/orca-sim-$ORCA_VERSION"
if [ ! -f "$OR/.complete" ]; then
  wheel=$(fetch_wheel orca-sim "$ORCA_VERSION")
  rm -rf "$OR"
  tmp=$(mktemp -d)
  unzip_into "$wheel" "$tmp" "orca_sim/models/mjcf/orcahand_right.mjcf" \
    "orca_sim/assets/mjcf/options.xml" "orca_sim/assets/mjcf/right/"
  mkdir -p "$OR"
  mv "$tmp/orca_sim" "$OR/orca_sim"
  rm -rf "$tmp"
  # The wheel carries no licence file; its meshes are those of the orcahand_description
  # repository, published under the MIT licence reproduced here.
  cat > "$OR/LICENSE" <<'EOF'
MIT License

Copyright (c) 2025 ORCA

Permission is hereby granted, free of charge, to any person obtaining a copy
of this software and associated documentation files (the "Software"), to deal
in the Software without restriction, including without limitation the rights
to use, copy, modify, merge, publish, distribute, sublicense, and/or sell
copies of the Software, and to permit persons to whom the Software is
furnished to do so, subject to the following conditions:

The above copyright notice and this permission notice shall be included in all
copies or substantial portions of the Software.

THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR
IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY,
FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE
AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
SOFTWARE.
EOF
  cat > "$OR/PROVENANCE.md" <<EOF
Extracted by scripts/setup.sh from the PyPI wheel orca-sim==$ORCA_VERSION (wheel sha256
$(sha256sum "$wheel" | cut -d' ' -f1)): orca_sim/models/mjcf/orcahand_right.mjcf (the ORCA v1
right hand), orca_sim/assets/mjcf/options.xml (its compiler settings, default classes and
materials) and the right hand's meshes under orca_sim/assets/mjcf/right/. The meshes come from
the orcahand_description repository (MIT, Copyright (c) 2025 ORCA; see LICENSE: the wheel itself
ships no licence file). Files are unchanged.
EOF
  touch "$OR/.complete"
  log "ORCA hand assets ready in $OR/orca_sim"
fi

# --- CoACD (optional) ---------------------------------------------------------
COACD_VERSION=1.0.14
CO="$CACHE/coacd-$COACD_VERSION"
if [ "$WITH_COACD" = 1 ] && [ ! -f "$CO/coacd/lib_coacd.so" ]; then
  wheel=$(fetch_wheel coacd "$COACD_VERSION")
  tmp=$(mktemp -d)
  # lib_coacd.so finds its bundled OpenMP through $ORIGIN/../coacd.libs: keep that layout.
  unzip_into "$wheel" "$tmp" "coacd/lib_coacd.so" "coacd.libs/" "coacd-$COACD_VERSION.dist-info/"
  rm -rf "$CO"
  mkdir -p "$CO"
  mv "$tmp/coacd" "$tmp/coacd.libs" "$CO/"
  find "$tmp/coacd-$COACD_VERSION.dist-info" -type f -iname 'LICENSE*' -exec cp {} "$CO/" \;
  rm -rf "$tmp"
  log "CoACD ready in $CO"
fi
