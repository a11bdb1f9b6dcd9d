"""Prints, per seed, the first env step with eval return >= 700, the final and the best."""
import csv
import glob
import os

here = os.path.dirname(os.path.abspath(__file__))
for path in sorted(glob.glob(os.path.join(here, "seed-*", "eval.csv"))):
    rows = list(csv.DictReader(open(path)))
    first = next((r["env_step"] for r in rows if float(r["mean_return"]) >= 700), None)
    best = max(float(r["mean_return"]) for r in rows)
    print(os.path.basename(os.path.dirname(path)), "first>=700:", first,
          "final:", rows[-1]["env_step"], rows[-1]["mean_return"], "best:", f"{best:.1f}")
