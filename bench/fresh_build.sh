#!/usr/bin/env bash
# How docs/setup.md's build times were measured: a fresh clone of this repository's HEAD,
# an empty CARGO_HOME (no registry index, no downloaded crates), no target directory.
# Usage: bench/fresh_build.sh test-first|train-first   (WORK=/tmp by default; needs ~12 GB)
# ORDER=test-first: cargo xtask test, then cargo xtask train until its first progress line.
# ORDER=train-first: cargo xtask train until its first progress line, then cargo xtask test --no-run.
set -uo pipefail
ORDER=$1
REPO=$(git -C "$(dirname "$0")" rev-parse --show-toplevel)
W=${WORK:-/tmp}/simoun-buildtime-$ORDER
rm -rf "$W"; mkdir -p "$W"
git clone -q "$REPO" "$W/simoun"
export CARGO_HOME="$W/cargo-home"
mkdir -p "$CARGO_HOME"
cd "$W/simoun"
echo "commit $(git rev-parse --short HEAD) order $ORDER start $(date -u +%FT%TZ)" | tee "$W/times.txt"
first_progress() {  # runs cargo xtask train until the trainer's first progress line
  local start=$(date +%s)
  ( cargo xtask train --run-dir "$W/run" --set eval_episodes=1 2>&1 & echo $! > "$W/train.pid"; wait ) \
    | while IFS= read -r line; do
        echo "$line" >> "$W/train.log"
        if [[ "$line" == "train: "* ]]; then
          echo "train: trainer started (its banner) after $(( $(date +%s) - start )) s" | tee -a "$W/times.txt"
        fi
        if [[ "$line" == *"step "*"/"*"%)"* ]]; then
          echo "train: first progress line after $(( $(date +%s) - start )) s" | tee -a "$W/times.txt"
          pkill -f "simoun train --run-dir $W/run" ; break
        fi
      done
}
run_test() {
  local start=$(date +%s)
  cargo xtask test "$@" > "$W/test.log" 2>&1; local rc=$?
  echo "test $*: rc $rc after $(( $(date +%s) - start )) s" | tee -a "$W/times.txt"
}
if [ "$ORDER" = test-first ]; then run_test; first_progress; else first_progress; run_test --no-run; fi
deps() { grep '^ *Compiling' "$1" | grep -vc '(/' ; }
echo "Compiling lines: test $(grep -c '^ *Compiling' "$W/test.log") (dependencies $(deps "$W/test.log")), train $(grep -c '^ *Compiling' "$W/train.log") (dependencies $(deps "$W/train.log"))" | tee -a "$W/times.txt"
echo "end $(date -u +%FT%TZ)" | tee -a "$W/times.txt"
du -sh "$W/simoun/target" | tee -a "$W/times.txt"
rm -rf "$W/simoun/target" "$W/cargo-home" "$W/simoun/.venv"
