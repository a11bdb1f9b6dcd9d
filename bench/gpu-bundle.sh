#!/usr/bin/env bash
# Makes `.gpu-bundle/`: what bench/gpu.sh needs on a GPU machine that has no Rust, no
# registry and no project venv (docs/gpu.md, "The prepared GPU script"). Run it here, after
# `cargo xtask setup`; it builds `simoun` with the GPU backends and copies in the libraries
# the binary loads (MuJoCo, the Python it was linked against) and the dm_control XMLs of
# the task the script trains on.
# Usage: bench/gpu-bundle.sh            (FEATURES=wgpu by default; OUT=.gpu-bundle;
#                                        AUTOTUNE=1 adds a build with burn's autotune,
#                                        FUSION=1 one with burn's fusion)
# FEATURES=wgpu,cuda adds burn's CUDA runtime, whose build downloads tracel's LLVM bundle
# from GitHub (cubecl-llvm's build script): it needs the internet, or that archive in
# ~/.cache/tracel, so it does not build where only the package registries are reachable.
set -euo pipefail
cd "$(git -C "$(dirname "$0")" rev-parse --show-toplevel)"
FEATURES=${FEATURES:-wgpu}
OUT=${OUT:-.gpu-bundle}

cargo build --release -p simoun-train --features "$FEATURES" --bin simoun
rm -rf "$OUT"
mkdir -p "$OUT/lib" "$OUT/suite"
# Without symbols, and compressed (the wgpu build is 80 MB stripped, 13 MB as xz): the
# device call carries 64 MiB at most. bench/gpu.sh unpacks it.
strip --strip-all -o "$OUT/simoun" target/release/simoun

# The shared libraries the binary resolves outside the system's own.
ldd "$OUT/simoun" | awk '/=> \// {print $3}' | while read -r lib; do
  case "$(basename "$lib")" in
    libmujoco*|libpython*) cp -L "$lib" "$OUT/lib/" && strip --strip-unneeded "$OUT/lib/$(basename "$lib")" ;;
  esac
done
xz -T0 -6 "$OUT/simoun"
# variant NAME FEATURE: also the same build with burn's FEATURE, as NAME (another full
# build of burn's GPU crates on 2 cores: about 20 minutes for autotune, 53 for fusion),
# for one of gpu.sh's steps.
variant() {
  cargo build --release -p simoun-train --features "$FEATURES,$2" --bin simoun
  strip --strip-all -o "$OUT/$1" target/release/simoun
  xz -T0 -6 "$OUT/$1"
}
# AUTOTUNE=1: gpu.sh's step E; FUSION=1: its step F.
[ "${AUTOTUNE:-0}" = 1 ] && variant simoun-autotune autotune
[ "${FUSION:-0}" = 1 ] && variant simoun-fusion fusion
# The default build back in target/release (a relink from cached artifacts).
if [ "${AUTOTUNE:-0}" = 1 ] || [ "${FUSION:-0}" = 1 ]; then
  cargo build --release -p simoun-train --features "$FEATURES" --bin simoun
fi
# The venv's dm_control, as `cargo xtask setup` installed it (found without importing it).
suite=$(.venv/bin/python -c 'import importlib.util as u; print(u.find_spec("dm_control").submodule_search_locations[0])')/suite
cp "$suite/cartpole.xml" "$OUT/suite/"
cp -r "$suite/common" "$OUT/suite/"
echo "features=$FEATURES autotune-variant=${AUTOTUNE:-0} fusion-variant=${FUSION:-0} commit=$(git rev-parse --short=12 HEAD)" > "$OUT/BUILD"
du -sh "$OUT"
ls -la "$OUT" "$OUT/lib"
