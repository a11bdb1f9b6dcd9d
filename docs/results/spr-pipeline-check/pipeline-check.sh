#!/bin/bash
# SPR pipeline check on atari-breakout: train, SIGTERM after learning started, resume.
set -u
cd "$(dirname "$0")/../../.."
BIN=$(realpath "${1:?the simoun binary}")
RUN=${2:-runs/spr-pipeline-check}
mkdir -p "$(dirname "$RUN")"
SETS="--set total_env_steps=2600 --set eval_every=1300 --set eval_episodes=2 --set checkpoint_every=500 --set atari.max_episode_steps=2000"
echo "\$ simoun train --task atari-breakout --agent spr --run-dir RUN $SETS"
echo "started $(date -u +%T)"
$BIN train --task atari-breakout --agent spr --run-dir $RUN $SETS > $RUN.part1.log 2>&1 &
PID=$!
while true; do
  last=$(tail -n 1 $RUN/train.csv 2>/dev/null | cut -d, -f1)
  if [[ "$last" =~ ^[0-9]+$ ]] && (( last >= 2100 )); then break; fi
  sleep 2
done
sleep 30
echo "\$ kill -TERM <pid>   (at $(date -u +%T); the last game logged ended at env step $last)"
kill -TERM $PID
wait $PID; echo "exit status $?"
grep -E "stopped by a signal|checkpoint at" $RUN.part1.log | tail -2
echo "\$ simoun train --resume RUN"
$BIN train --resume $RUN > $RUN.part2.log 2>&1; echo "exit status $?"
grep -E "train:|eval at|checkpoint at" $RUN.part2.log
echo "finished $(date -u +%T)"
