#!/usr/bin/env python3
"""The mean horizon of a comparison folder's adaptive runs, for random-stop:mean=<m> (the control
with the same mean horizon and no uncertainty; docs/rollout-rules.md).

  python3 experiments/matched_horizon.py FOLDER SEEDS CAP

Reads FOLDER/seed_<k>/episodes.csv for k = 0 .. SEEDS-1: simulated transitions kept per start
state (mean_horizon), averaged over the learning steps of those runs, each episode's mean
weighted by its length, rounded to 2 decimals. A diverged run (a FAILED file) is left out. Prints
m on stdout and the seeds it came from on stderr. Exits 2, naming the problem, when a run is
neither complete nor failed, when no run has a learning step, or when m is outside (0, CAP),
which random-stop:mean accepts. Plain Python 3, standard library only.
"""
import csv
import math
import os
import sys


def matched(folder, seeds, cap):
    num = den = 0.0
    used, failed = [], []
    for seed in range(seeds):
        run = os.path.join(folder, f"seed_{seed}")
        if os.path.isfile(os.path.join(run, "FAILED")):
            failed.append(seed)  # diverged: no horizon to measure
            continue
        path = os.path.join(run, "episodes.csv")
        if not os.path.isfile(path):
            raise ValueError(f"seed {seed} under {folder} is neither complete nor failed")
        used.append(seed)
        for r in csv.DictReader(open(path)):
            h = float(r["mean_horizon"])
            if not math.isnan(h):
                num += h * int(r["length"])
                den += int(r["length"])
    if den == 0:
        raise ValueError(f"the runs under {folder} have no learning step")
    m = round(num / den, 2)
    if not 0 < m < cap:
        raise ValueError(f"{m} is outside (0, {cap}), which random-stop:mean accepts")
    source = f"from adaptive seeds {', '.join(map(str, used))}"
    if failed:
        source += f"; diverged, left out: {', '.join(map(str, failed))}"
    return m, source


def main(argv):
    try:
        folder, seeds, cap = argv[0], int(argv[1]), int(argv[2])
        if seeds < 1 or cap < 1:
            raise ValueError(f"SEEDS {seeds} and CAP {cap} must be positive")
        m, source = matched(folder, seeds, cap)
    except (IndexError, ValueError) as e:
        print(f"matched_horizon: {e if str(e) else 'usage'}; expected FOLDER SEEDS CAP with complete runs", file=sys.stderr)
        sys.exit(2)
    print(f"{m:.2f}")
    print(source, file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
