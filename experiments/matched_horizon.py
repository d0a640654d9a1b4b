#!/usr/bin/env python3
"""The mean horizon of a comparison folder's adaptive runs, for random-stop:mean=<m> (the control
with the same mean horizon and no uncertainty; docs/rollout-rules.md), or the mean of another
per-episode column, for a control matched to it.
  python3 experiments/matched_horizon.py FOLDER SEEDS CAP [--first-seed F] [--column C] [--divide D]
Reads FOLDER/seed_<k>/episodes.csv for k = F .. F+SEEDS-1 (F default 0): column C (default
mean_horizon, the simulated transitions kept per start state) averaged over the learning steps of
those runs, each episode's mean weighted by its length, divided by D (default 1), rounded to 2
decimals. Episodes whose C is nan (no learning step) do not count. A diverged run (a FAILED file)
is left out. Prints m on stdout and the seeds it came from on stderr. Exits 2, naming the
problem, when an argument is malformed, when a run is neither complete nor failed, when a run
lacks column C, when no run has a learning step, or when m is outside (0, CAP) (random-stop:mean
accepts that range). Plain Python 3, standard library only.
  e.g. the mean simulated-loss weight of `--sim-update weight` (picked / N_rollout, N_rollout 32):
  matched_horizon.py <folder>/adaptive 20 1 --first-seed 20 --column mean_sim_trained --divide 32
"""
import csv
import math
import os
import sys


def matched(folder, seeds, cap, first=0, column="mean_horizon", divide=1.0):
    num = den = 0.0
    used, failed = [], []
    for seed in range(first, first + seeds):
        run = os.path.join(folder, f"seed_{seed}")
        if os.path.isfile(os.path.join(run, "FAILED")):
            failed.append(seed)  # diverged: nothing to measure
            continue
        path = os.path.join(run, "episodes.csv")
        if not os.path.isfile(path):
            raise ValueError(f"seed {seed} under {folder} is neither complete nor failed")
        used.append(seed)
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            if column not in (reader.fieldnames or []):
                raise ValueError(f"{path} has no column '{column}'")
            for r in reader:
                h = float(r[column])
                if not math.isnan(h):
                    num += h * int(r["length"])
                    den += int(r["length"])
    if den == 0:
        raise ValueError(f"the runs under {folder} have no learning step")
    m = round(num / den / divide, 2)
    if not 0 < m < cap:
        raise ValueError(f"{m} is outside (0, {cap})")
    source = f"from adaptive seeds {', '.join(map(str, used))}"
    if column != "mean_horizon":
        source = f"{column} / {divide:g} from seeds {', '.join(map(str, used))}"
    if failed:
        source += f"; diverged, left out: {', '.join(map(str, failed))}"
    return m, source


def main(argv):
    try:
        options = {"--first-seed": "0", "--column": "mean_horizon", "--divide": "1"}
        positional, given = [], set()
        i = 0
        while i < len(argv):
            if argv[i] in options:
                if argv[i] in given:
                    raise ValueError(f"{argv[i]} is given twice")
                given.add(argv[i])
                if i + 1 >= len(argv):
                    raise ValueError(f"{argv[i]} needs a value")
                options[argv[i]] = argv[i + 1]
                i += 2
            elif argv[i].startswith("--"):
                raise ValueError(f"option '{argv[i]}' is unknown (expected --first-seed, --column or --divide)")
            else:
                positional.append(argv[i])
                i += 1
        if len(positional) != 3:
            raise ValueError(f"{len(positional)} positional arguments given")
        folder, seeds, cap = positional[0], int(positional[1]), int(positional[2])
        first, divide = int(options["--first-seed"]), float(options["--divide"])
        if seeds < 1 or cap < 1:
            raise ValueError(f"SEEDS {seeds} and CAP {cap} must be positive")
        if first < 0:
            raise ValueError(f"--first-seed {first} must be >= 0")
        if not divide > 0 or math.isinf(divide):
            raise ValueError(f"--divide {options['--divide']} must be a positive finite number")
        m, source = matched(folder, seeds, cap, first, options["--column"], divide)
    except ValueError as e:
        print(f"matched_horizon: {e}; expected FOLDER SEEDS CAP [--first-seed F] [--column C] [--divide D] with complete runs",
              file=sys.stderr)
        sys.exit(2)
    print(f"{m:.2f}")
    print(source, file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
