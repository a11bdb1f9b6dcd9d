"""Per seed: the first env step with eval return >= THRESHOLD, the final and the best.

Usage: .venv/bin/python docs/results/summary.py RESULTS_DIR THRESHOLD
Reads RESULTS_DIR/seed-*/eval.csv.
"""
import csv
import glob
import os
import sys

results, threshold = sys.argv[1], float(sys.argv[2])
for path in sorted(glob.glob(os.path.join(results, "seed-*", "eval.csv"))):
    rows = list(csv.DictReader(open(path)))
    first = next((r["env_step"] for r in rows if float(r["mean_return"]) >= threshold), None)
    best = max(float(r["mean_return"]) for r in rows)
    print(os.path.basename(os.path.dirname(path)), f"first>={threshold:g}:", first,
          "final:", rows[-1]["env_step"], rows[-1]["mean_return"], "best:", f"{best:.1f}")
