#!/usr/bin/env python3
"""Compute cost per env step of a report's runs, per strategy, relative to a base strategy.
  python3 experiments/run_costs.py PER_RUN_METRICS.csv [--base none] [--seeds LO:HI]
Reads the per_run_metrics.csv that strategy_differences.py --report --write writes (columns
strategy, seed, ms_per_env_step: a run's wall milliseconds per env step, learning included) and
prints, per strategy in the file's order, over the runs with LO <= seed < HI (default all), the
median ms per env step with its [min, max] and the ratio of that median to the base strategy's
median. These are wall times of the runs as they ran: compare only runs that shared the same
machine and load (e.g. one block of a study). Bad input exits 2 naming the value, with nothing on
stdout. Plain Python 3, standard library only.
"""
import csv
import math
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cli_types  # noqa: E402


seed_range = cli_types.int_pair(":", lambda lo, hi: 0 <= lo < hi, "LO:HI with 0 <= LO < HI")


def costs(path, base, seeds):
    """[(strategy, runs, median, min, max, median / base median)] over the seeds in [lo, hi)."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = {"strategy", "seed", "ms_per_env_step"} - set(reader.fieldnames or [])
        if missing:
            raise ValueError(f"{path} lacks the columns {', '.join(sorted(missing))}; expected a per_run_metrics.csv")
        per = {}
        for r in reader:
            if seeds is None or seeds[0] <= int(r["seed"]) < seeds[1]:
                v = float(r["ms_per_env_step"])
                if not (math.isfinite(v) and v > 0):
                    raise ValueError(f"{r['strategy']} seed {r['seed']} has ms_per_env_step {r['ms_per_env_step']}; expected a positive number")
                per.setdefault(r["strategy"], []).append(v)
    if base not in per:
        raise ValueError(f"--base '{base}' has no run in {path} at these seeds; expected one of {', '.join(per) or 'none'}")
    b = statistics.median(per[base])
    return [(s, len(v), statistics.median(v), min(v), max(v), statistics.median(v) / b) for s, v in per.items()]


def main(argv=None):
    ap = cli_types.parser("run_costs", __doc__)
    ap.add_argument("metrics", metavar="PER_RUN_METRICS.csv")
    ap.add_argument("--base", default="none", action=cli_types.Once, help="the strategy the ratios divide by")
    ap.add_argument("--seeds", type=seed_range, default=None, action=cli_types.Once, help="LO:HI, HI exclusive")
    args = ap.parse_args(argv)
    try:
        rows = costs(args.metrics, args.base, args.seeds)
    except (OSError, ValueError) as e:
        print(f"run_costs: {e}", file=sys.stderr)
        sys.exit(2)
    print(f"| strategy | runs | ms / env step, median [min, max] | against {args.base} |")
    print("|---|---|---|---|")
    for s, n, med, lo, hi, ratio in rows:
        print(f"| {s} | {n} | {med:.2f} [{lo:.2f}, {hi:.2f}] | {ratio:.1f}x |")


if __name__ == "__main__":
    main()
