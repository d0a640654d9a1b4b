#!/usr/bin/env python3
"""Env steps/s of any agent under two or more builds, side by side.

Runs `compare_agents --agent A --env E --strategies S --seeds 1 --episodes N --jobs 1` (one
run, one thread) with every --bin binary given (e.g. the build of an older commit and the
current one; compare_agents exists at every commit since the agent registry), interleaved
round-robin R times so that every binary sees the same machine load, and prints per binary the
median env steps/s (the run's env steps over its episodes' wall seconds, from episodes.csv,
start-up excluded) with the range, the env steps of the run and the speed relative to the first
binary. Standard library only; no timing is asserted.

  python3 experiments/agent_speed.py --bin OLD/compare_agents --bin build/experiments/compare_agents \\
      --agent dynaq --env CartPole-v1 --strategy fixed3 --episodes 30 --repeats 3
  python3 experiments/agent_speed.py --bin OLD/compare_agents --bin build/experiments/compare_agents \\
      --agent ddpg --env Pendulum-v1 --strategy fixed3 --episodes 15 --repeats 3
"""
import argparse
import csv
import os
import shutil
import statistics
import subprocess
import sys
import tempfile


def run(binary, args, out):
    shutil.rmtree(out, ignore_errors=True)
    # --first-seed only when needed: older builds do not have it.
    cmd = [binary, "--agent", args.agent, "--env", args.env, "--strategies", args.strategy, "--seeds", "1",
           "--episodes", str(args.episodes), "--jobs", "1", "--no-plots", "--out", out, "--log-level", "warn"]
    if args.seed:
        cmd += ["--first-seed", str(args.seed)]
    p = subprocess.run(cmd, capture_output=True, text=True,
                       env=dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1"))
    runs = [os.path.join(d, f"seed_{args.seed}", "episodes.csv") for d in (os.path.join(out, s) for s in os.listdir(out))
            if os.path.isdir(d)] if os.path.isdir(out) else []
    runs = [r for r in runs if os.path.exists(r)]
    if p.returncode != 0 or len(runs) != 1:
        sys.exit(f"agent_speed: {' '.join(cmd)} failed (exit {p.returncode}); expected one run's episodes.csv:\n{p.stderr}")
    rows = list(csv.DictReader(open(runs[0])))
    steps = sum(int(r["length"]) for r in rows)
    wall = sum(float(r["wall_seconds"]) for r in rows)
    return steps, steps / wall


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", action="append", required=True, help="a compare_agents binary (repeatable)")
    ap.add_argument("--agent", default="dynaq", help="agent label")
    ap.add_argument("--env", default="CartPole-v1")
    ap.add_argument("--strategy", default="fixed3", help="one strategy label")
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    for b in args.bin:
        if not os.path.exists(b):
            sys.exit(f"agent_speed: --bin '{b}' does not exist; expected the path of a compare_agents binary")
    if args.episodes < 1 or args.repeats < 1 or args.seed < 0 or "," in args.strategy:
        sys.exit(f"agent_speed: --episodes {args.episodes} / --repeats {args.repeats} / --seed {args.seed} / "
                 f"--strategy '{args.strategy}' are invalid; expected >= 1, >= 1, >= 0 and one label")
    results = [[] for _ in args.bin]  # by position: the same binary may be given twice
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for i, b in enumerate(args.bin):
                results[i].append(run(b, args, os.path.join(tmp, str(i))))
    print(f"{args.agent} on {args.env}, {args.strategy}, seed {args.seed}, {args.episodes} episodes, "
          f"{args.repeats} interleaved repeats")
    print("| binary | env steps/s (median) | range | env steps | vs first |")
    print("|---|---|---|---|---|")
    base = None
    for b, rs in zip(args.bin, results):
        sps = [r[1] for r in rs]
        m = statistics.median(sps)
        base = base or m
        print(f"| {b} | {m:.1f} | {min(sps):.1f}-{max(sps):.1f} | {rs[0][0]} | {m / base:.2f}x |")


if __name__ == "__main__":
    main()
