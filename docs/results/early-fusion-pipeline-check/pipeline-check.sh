#!/bin/bash
# early-fusion pipeline check on cartpole-swingup at the cpu-comparison's size: train, SIGTERM, resume.
set -u
cd "$(dirname "$0")/../../.."
BIN=$(realpath "${1:?the simoun binary}")
RUN=${2:-runs/early-fusion-pipeline-check}
mkdir -p "$(dirname "$RUN")"
SETS="--agent early-fusion --set frame_size=64 --set render_size=80 --set render_quality=fast --set agent.encoder.height=64 --set agent.encoder.width=64 --set batch_size=32 --set init_transitions=250 --set total_env_steps=8000 --set eval_every=4000 --set eval_episodes=5 --set checkpoint_every=1000 --set eval_video=false"
echo "\$ simoun train --task cartpole-swingup --run-dir RUN $SETS"
echo "started $(date -u +%T)"
$BIN train --task cartpole-swingup --run-dir $RUN $SETS > $RUN.part1.log 2>&1 &
PID=$!
while true; do
  last=$(tail -n 1 $RUN/train.csv 2>/dev/null | cut -d, -f1)
  if [[ "$last" =~ ^[0-9]+$ ]] && (( last >= 5000 )); then break; fi
  sleep 2
done
sleep 20
echo "\$ kill -TERM <pid>   (at $(date -u +%T); the last episode logged ended at env step $last)"
kill -TERM $PID
wait $PID; echo "exit status $?"
grep -E "stopped by a signal|checkpoint at" $RUN.part1.log | tail -2
echo "\$ simoun train --resume RUN"
$BIN train --resume $RUN > $RUN.part2.log 2>&1; echo "exit status $?"
grep -E "train:|eval at|checkpoint at" $RUN.part2.log
echo "finished $(date -u +%T)"
