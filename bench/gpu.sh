#!/usr/bin/env bash
# The GPU figures (docs/gpu.md, "The prepared GPU script"): on one GPU machine, within step
# limits that add up to 8 min 10 s (10 min 10 s with a cuda bundle), with the binary and
# libraries of bench/gpu-bundle.sh (made beforehand where Rust is), and the machine's own Python with PyTorch for the reference:
#   A. `bench update` on cuda beside the PyTorch reference on the same card (b128 and b64,
#      84x84, the paper's module at full resolution), each process's peak GPU memory;
#   B. the same update on wgpu (our side only; the reference is A's; beside the reference
#      on the card when the bundle has no cuda backend, and then A is skipped);
#   D. the update with the structure attention's one-map path instead of the fused kernels
#      (cuda, or wgpu without a card), at the first batch: what the fused kernels change;
#   E. the same with burn's autotune on (the bundle's autotune build, AUTOTUNE=1);
#   F. the same with burn's fusion on (the bundle's fusion build, FUSION=1);
#   C. a short cartpole-swingup training on the GPU: env steps/s and updates/s.
# Usage: bench/gpu.sh [--small]   from the repository root.
#   --small: tiny sizes, for a software Vulkan adapter (lavapipe), where it proves that the
#   script runs to its end and nothing about speed.
# Environment: BUNDLE (default .gpu-bundle), OUT (where the figures go; default
# target/gpu-figures), PYTHON (default python3).
set -uo pipefail
cd "$(dirname "$0")/.."
BUNDLE=${BUNDLE:-.gpu-bundle}
OUT=${OUT:-target/gpu-figures}
PYTHON=${PYTHON:-python3}
SMALL=0
[ "${1:-}" = --small ] && SMALL=1
mkdir -p "$OUT"
SUMMARY="$OUT/summary.txt"
: > "$SUMMARY"
say() { echo "gpu.sh: $*" | tee -a "$SUMMARY"; }

[ -f "$BUNDLE/simoun.xz" ] || { echo "gpu.sh: $BUNDLE/simoun.xz not found: run bench/gpu-bundle.sh first" >&2; exit 2; }
BIN=$(mktemp -d)
# unpack NAME: the bundle's NAME.xz as an executable $BIN/NAME (xz, or Python's lzma).
unpack() {
  if command -v xz >/dev/null; then
    xz -dc "$BUNDLE/$1.xz" > "$BIN/$1"
  else
    "$PYTHON" -c 'import lzma, shutil, sys; shutil.copyfileobj(lzma.open(sys.argv[1]), open(sys.argv[2], "wb"))' \
      "$BUNDLE/$1.xz" "$BIN/$1"
  fi
  chmod +x "$BIN/$1"
}
unpack simoun
# The device tool's recipe for the GL and Vulkan loaders, where they were carried as .debs.
if [ -d .gl ] && [ "$(id -u)" = 0 ]; then
  for f in .gl/*.deb; do dpkg -x "$f" /; done
  ldconfig
fi
export LD_LIBRARY_PATH="$PWD/$BUNDLE/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export SIMOUN_DMC_SUITE="$PWD/$BUNDLE/suite"
export MUJOCO_GL=egl
SIMOUN="$BIN/simoun"
# Peak host memory of each step where GNU time is there.
timed() { local what=$1; shift
  if [ -x /usr/bin/time ]; then /usr/bin/time -f "gpu.sh: $what peak host RSS %M KiB, %e s" "$@"; else "$@"; fi; }
say "bundle: $(cat "$BUNDLE/BUILD" 2>/dev/null), started $(date -u +%FT%TZ)"

CUDA=0
if command -v nvidia-smi >/dev/null && nvidia-smi -L >/dev/null 2>&1; then
  CUDA=1
  say "card: $(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader)"
else
  say "card: none (no nvidia-smi): wgpu on whatever Vulkan adapter there is"
fi
# Whether the bundle has burn's CUDA runtime (its build needs the internet; see
# bench/gpu-bundle.sh). Without it the card runs wgpu, beside PyTorch on cuda.
CUDA_BUILD=0
grep -q "features=[^ ]*cuda" "$BUNDLE/BUILD" 2>/dev/null && CUDA_BUILD=1
[ "$CUDA" = 1 ] && [ "$CUDA_BUILD" = 0 ] && say "the bundle has no cuda backend: A is skipped, B runs beside PyTorch on cuda"

if [ "$SMALL" = 1 ]; then
  SIZES=(--batch 8,4 --encoder-batch 8 --size 40 --repeats 1)
  TRAIN=(--set total_env_steps=2400 --set init_transitions=100 --set batch_size=8
         --set frame_size=40 --set render_size=48 --set agent.encoder.height=40
         --set agent.encoder.width=40 --set eval_every=100000)
  ONE_BATCH=(--batch 8 --encoder-batch 8 --size 40 --repeats 1)
  # E's tuning on a software adapter outlasts its limit (exit 124); the script goes on.
  T_UPDATE=300 T_WGPU=300 T_ONE_MAP=200 T_AUTOTUNE=60 T_FUSION=200 T_TRAIN=240
else
  SIZES=(--batch 128,64 --encoder-batch 128 --size 84 --repeats 3)
  ONE_BATCH=(--batch 128 --encoder-batch 128 --size 84 --repeats 3)
  TRAIN=(--set total_env_steps=500000 --set eval_every=1000000)
  # E's warm-ups include autotune's first tuning of every kernel shape, hence its margin.
  T_UPDATE=200 T_WGPU=120 T_ONE_MAP=60 T_AUTOTUNE=90 T_FUSION=60 T_TRAIN=80
fi
BACKEND=wgpu
[ "$CUDA" = 1 ] && [ "$CUDA_BUILD" = 1 ] && BACKEND=cuda

# Per-process GPU memory every 250 ms while a step runs (nvidia-smi only).
MEM="$OUT/gpu-memory.csv"
echo "step,pid,process,used_mib" > "$MEM"
sampler=""
start_sampler() {
  [ "$CUDA" = 1 ] || return 0
  local step=$1
  ( while :; do
      nvidia-smi --query-compute-apps=pid,process_name,used_memory --format=csv,noheader,nounits 2>/dev/null \
        | sed "s/^/$step,/; s/, /,/g" >> "$MEM"
      sleep 0.25
    done ) &
  sampler=$!
}
stop_sampler() {
  [ -n "$sampler" ] && kill "$sampler" 2>/dev/null && wait "$sampler" 2>/dev/null
  sampler=""
  [ "$CUDA" = 1 ] || return 0
  awk -F, -v s="$1" '$1 == s { if ($4 > peak[$3]) peak[$3] = $4 }
    END { for (p in peak) printf "gpu.sh: %s peak GPU memory of %s: %d MiB\n", s, p, peak[p] }' "$MEM" \
    | tee -a "$SUMMARY"
}

# A. cuda beside PyTorch on the same card.
if [ "$CUDA" = 1 ] && [ "$CUDA_BUILD" = 1 ]; then
  start_sampler cuda-update
  timed cuda-update timeout "$T_UPDATE" "$SIMOUN" bench update --backend cuda --reference-device cuda \
    --reference-python "$PYTHON" "${SIZES[@]}" 2>&1 | tee "$OUT/bench-update-cuda.txt"
  say "cuda update bench exit ${PIPESTATUS[0]}"
  stop_sampler cuda-update
fi

# B. wgpu: our side alone, or beside PyTorch on the card when A did not run.
REFERENCE=(--skip-reference true)
if [ "$CUDA" = 1 ] && [ "$CUDA_BUILD" = 0 ]; then
  REFERENCE=(--reference-device cuda --reference-python "$PYTHON")
  T_WGPU=$T_UPDATE
fi
start_sampler wgpu-update
timed wgpu-update timeout "$T_WGPU" "$SIMOUN" bench update --backend wgpu "${REFERENCE[@]}" "${SIZES[@]}" \
  2>&1 | tee "$OUT/bench-update-wgpu.txt"
say "wgpu update bench exit ${PIPESTATUS[0]}"
stop_sampler wgpu-update

# D. The one-map structure attention in place of the fused kernels, our side alone.
start_sampler one-map-update
timed one-map-update timeout "$T_ONE_MAP" "$SIMOUN" bench update --backend "$BACKEND" --skip-reference true \
  --attention one-map "${ONE_BATCH[@]}" 2>&1 | tee "$OUT/bench-update-one-map.txt"
say "one-map update bench on $BACKEND exit ${PIPESTATUS[0]}"
stop_sampler one-map-update

# E, F. burn's autotune, burn's fusion (the bundle's variant builds, where it has them),
# our side alone. variant_step LETTER NAME LIMIT BUNDLE_FLAG
variant_step() {
  local step=$1 name=$2 limit=$3 flag=$4
  if [ -f "$BUNDLE/simoun-$name.xz" ]; then
    unpack "simoun-$name"
    start_sampler "$name-update"
    timed "$name-update" timeout "$limit" "$BIN/simoun-$name" bench update --backend "$BACKEND" \
      --skip-reference true "${ONE_BATCH[@]}" 2>&1 | tee "$OUT/bench-update-$name.txt"
    say "$name update bench on $BACKEND exit ${PIPESTATUS[0]}"
    stop_sampler "$name-update"
  else
    say "no $name build in the bundle ($flag=1 bench/gpu-bundle.sh): $step skipped"
  fi
}
variant_step E autotune "$T_AUTOTUNE" AUTOTUNE
variant_step F fusion "$T_FUSION" FUSION
grep -h "peak host RSS" "$OUT"/bench-update-*.txt >> "$SUMMARY" || true

# C. A short training run, timed from its own progress lines.
RUN=$(mktemp -d)/run
# Each line timestamped as it comes, so `tr` must not hold its output back.
LINEBUF=()
command -v stdbuf >/dev/null && LINEBUF=(stdbuf -oL)
start_sampler train
timeout "$T_TRAIN" "$SIMOUN" train --backend "$BACKEND" --task cartpole-swingup --observation pixels \
  --seed 1 --run-dir "$RUN" --set eval_video=false --set eval_episodes=1 "${TRAIN[@]}" 2>&1 \
  | "${LINEBUF[@]}" tr '\r' '\n' | while IFS= read -r line; do echo "$(date +%s.%N) $line"; done > "$OUT/train.log"
stop_sampler train
cp "$RUN/train.csv" "$OUT/train.csv" 2>/dev/null
# env steps/s over the progress lines (random phase and learning phase together), and the
# last updates/s the trainer printed.
awk '/ step [0-9]+\/[0-9]+ / { for (i = 1; i <= NF; i++) if ($i == "step") { split($(i+1), s, "/"); step = s[1] }
       if (!t0) { t0 = $1; s0 = step } t1 = $1; s1 = step
       for (i = 1; i <= NF; i++) if ($i == "updates/s") ups = $(i-1) }
     END { if (t1 > t0) printf "gpu.sh: train on '"$BACKEND"': %d env steps in %.0f s = %.1f env steps/s; last %s updates/s\n",
             s1 - s0, t1 - t0, (s1 - s0) / (t1 - t0), ups
           else print "gpu.sh: train on '"$BACKEND"': no progress lines (see train.log)" }' "$OUT/train.log" \
  | tee -a "$SUMMARY"
grep -m1 -E "expected wall time" "$OUT/train.log" | cut -d' ' -f2- | sed 's/^/gpu.sh: /' | tee -a "$SUMMARY"
say "finished $(date -u +%FT%TZ)"
