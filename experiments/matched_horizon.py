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

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cli_types  # noqa: E402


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
            raise ValueError(f"seed {seed} under {folder} is neither complete nor failed; expected every run finished")
        used.append(seed)
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            if column not in (reader.fieldnames or []):
                raise ValueError(f"{path} has no column '{column}'; expected one of {', '.join(reader.fieldnames or [])}")
            for r in reader:
                h = float(r[column])
                if not math.isnan(h):
                    num += h * int(r["length"])
                    den += int(r["length"])
    if den == 0:
        raise ValueError(f"the runs under {folder} have no learning step; expected runs with rollouts")
    m = round(num / den / divide, 2)
    if not 0 < m < cap:
        raise ValueError(f"m = {m} is outside (0, {cap}); expected a mean inside it (CAP)")
    source = f"from adaptive seeds {', '.join(map(str, used))}"
    if column != "mean_horizon":
        source = f"{column} / {divide:g} from seeds {', '.join(map(str, used))}"
    if failed:
        source += f"; diverged, left out: {', '.join(map(str, failed))}"
    return m, source


def main(argv=None):
    ap = cli_types.parser("matched_horizon", __doc__)
    ap.add_argument("folder", metavar="FOLDER", help="an arm's folder of seed_<k> runs")
    ap.add_argument("seeds", metavar="SEEDS", type=cli_types.count(1), help="runs to read")
    ap.add_argument("cap", metavar="CAP", type=cli_types.count(1), help="m must lie in (0, CAP)")
    ap.add_argument("--first-seed", type=cli_types.count(0), default=0, action=cli_types.Once, help="first seed read")
    ap.add_argument("--column", default="mean_horizon", action=cli_types.Once, help="episodes.csv column averaged")
    ap.add_argument("--divide", type=cli_types.real(0, math.inf), default=1.0, action=cli_types.Once,
                    help="divisor of the mean")
    args = ap.parse_args(argv)
    try:
        m, source = matched(args.folder, args.seeds, args.cap, args.first_seed, args.column, args.divide)
    except ValueError as e:
        print(f"matched_horizon: {e}", file=sys.stderr)
        sys.exit(2)
    print(f"{m:.2f}")
    print(source, file=sys.stderr)


if __name__ == "__main__":
    main()
