#!/usr/bin/env python3
"""Progress and projected wall time of a (possibly unfinished) comparison folder.

Reads <out>/<strategy>/seed_<n>/episodes.csv (written atomically when a run completes, so every
file found is a finished run) and prints, per strategy, the completed runs and the compute
seconds per run (the sum of the episodes' wall_seconds), then projects the wall time of the
whole comparison as (sum over strategies of mean seconds per run x seeds) / jobs. The projection
assumes the runs still to do cost what the completed ones did; early seeds are no cheaper than
late ones, so it is unbiased, but with few completed runs per strategy it is rough.

  python3 experiments/comparison_progress.py runs/paper_cartpole_20x200 --seeds 20 --jobs 2
"""
import argparse
import csv
import os
import statistics
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", help="the comparison's output folder")
    ap.add_argument("--seeds", type=int, required=True, help="seeds per strategy the comparison will have")
    ap.add_argument("--jobs", type=int, default=2, help="runs in parallel")
    ap.add_argument("--strategies", default="none,fixed1,fixed2,fixed3,fixed5,fixed10,adaptive,adaptive-unnorm",
                    help="the comparison's strategies (default: paper_cartpole's 8)")
    args = ap.parse_args()
    if not os.path.isdir(args.out):
        sys.exit(f"comparison_progress: '{args.out}' is not a folder; expected a comparison's output folder")
    if args.seeds < 1 or args.jobs < 1:
        sys.exit(f"comparison_progress: --seeds {args.seeds} / --jobs {args.jobs} are invalid; expected >= 1")
    rows = []
    for strategy in args.strategies.split(","):
        folder = os.path.join(args.out, strategy)
        seconds = []
        for seed in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
            path = os.path.join(folder, seed, "episodes.csv")
            if not os.path.isfile(path):
                continue
            with open(path, newline="") as fh:
                seconds.append(sum(float(r["wall_seconds"]) for r in csv.DictReader(fh)))
        rows.append((strategy, seconds))
    if not rows or not any(s for _, s in rows):
        sys.exit(f"comparison_progress: no completed run under '{args.out}'")
    print("| strategy | runs done | compute s per run (median) | projected compute s for all seeds |")
    print("|---|---|---|---|")
    total = 0.0
    done = 0
    missing = []
    for strategy, seconds in rows:
        if not seconds:
            print(f"| {strategy} | 0 | n/a | n/a |")
            missing.append(strategy)
            continue
        per_run = statistics.mean(seconds)
        total += per_run * args.seeds
        done += len(seconds)
        print(f"| {strategy} | {len(seconds)} | {statistics.median(seconds):.0f} | {per_run * args.seeds:.0f} |")
    print(f"\n{done} runs done. Projected wall time of the whole comparison at {args.jobs} jobs: "
          f"{total / args.jobs:.0f} s ({total / args.jobs / 3600:.2f} h), from the mean seconds per run.")
    if missing:
        print(f"Incomplete projection: no completed run of {', '.join(missing)} (counted as 0).")


if __name__ == "__main__":
    main()
