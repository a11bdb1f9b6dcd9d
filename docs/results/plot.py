"""Learning curves from eval.csv files: one line per seed, mean +- std shaded.

Usage: .venv/bin/python docs/results/plot.py RESULTS_DIR TITLE
       .venv/bin/python docs/results/plot.py --out PNG TITLE DIR=LABEL [DIR=LABEL ...]
The first form reads RESULTS_DIR/seed-*/eval.csv (columns env_step,mean_return,std_return,...)
and writes RESULTS_DIR/learning_curve.png; the second puts several result directories in one
figure, each seed labelled `LABEL, seed-N`.
"""
import csv
import glob
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    steps, means, stds = [], [], []
    with open(path) as f:
        for row in csv.DictReader(f):
            steps.append(int(row["env_step"]))
            means.append(float(row["mean_return"]))
            stds.append(float(row["std_return"]))
    return steps, means, stds


def main():
    if sys.argv[1] == "--out":
        out, title = sys.argv[2], sys.argv[3]
        runs = [arg.split("=", 1) for arg in sys.argv[4:]]
    else:
        title = sys.argv[2]
        out = os.path.join(sys.argv[1], "learning_curve.png")
        runs = [(sys.argv[1], "")]
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for results, label in runs:
        for path in sorted(glob.glob(os.path.join(results, "seed-*", "eval.csv"))):
            seed = os.path.basename(os.path.dirname(path))
            steps, means, stds = read(path)
            name = f"{label}, {seed}" if label else seed
            ax.plot(steps, means, marker="o", markersize=3, label=name)
            ax.fill_between(steps, [m - s for m, s in zip(means, stds)],
                            [m + s for m, s in zip(means, stds)], alpha=0.15)
    ax.set_xlabel("environment steps (action repeat counted)")
    ax.set_ylabel("evaluation return (mean action)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(out)


if __name__ == "__main__":
    main()
