#!/usr/bin/env python3
"""How long would a sweep take split into N shards? Replays the measured per-run compute times
of a finished sweep (the wall_seconds column of every <strategy>/seed_<n>/episodes.csv, from a
folder or a .tar.xz of one) through the schedule run_comparison follows: each shard runs its
cost-balanced share first (the longest-first partition of framework/experiment.cpp, with
estimated_run_cost's 1 + 0.6 x max horizon), then takes the other shards' unclaimed runs,
dearest first. One core per shard, all shards starting together, and each run as long as it was
measured (the machine's per-core speed; no slowdown from running many at once).

  shard_estimate.py docs/results/paper_cartpole_20x200/episodes.tar.xz --shards 32

Paper strategies only (none, fixedH, adaptive*, whose cost bound is the cap --max-horizon)."""
import argparse
import csv
import io
import os
import re
import sys
import tarfile


def run_seconds(source):
    """{(strategy, seed): seconds} from a folder or a .tar.xz of <strategy>/seed_<n>/episodes.csv."""
    out = {}
    pat = re.compile(r"(?:^|/)([^/]+)/seed_(\d+)/episodes\.csv$")

    def add(name, text):
        m = pat.search(name)
        if m:
            out[(m.group(1), int(m.group(2)))] = sum(float(r["wall_seconds"]) for r in csv.DictReader(io.StringIO(text)))

    if os.path.isdir(source):
        for d, _, files in os.walk(source):
            if "episodes.csv" in files:
                p = os.path.join(d, "episodes.csv")
                add(os.path.relpath(p, source), open(p).read())
    else:
        with tarfile.open(source) as t:
            for m in t.getmembers():
                if m.isfile():
                    add(m.name, t.extractfile(m).read().decode())
    return out


def estimated_cost(strategy, cap):
    if strategy == "none":
        return 1.0
    m = re.fullmatch(r"fixed(\d+)", strategy)
    if m:
        return 1.0 + 0.6 * int(m.group(1))
    if strategy.startswith("adaptive"):
        return 1.0 + 0.6 * cap
    sys.exit(print(f"shard_estimate: strategy '{strategy}' is not one of the paper's; expected none, fixedH, adaptive*",
                   file=sys.stderr) or 2)


def partition(specs, cost, n):
    """The shards' shares, as shard_runs computes them (stable longest-first greedy)."""
    order = sorted(range(len(specs)), key=lambda i: -cost[i])  # sorted() is stable
    load, share = [0.0] * n, [[] for _ in range(n)]
    for i in order:
        to = min(range(n), key=lambda j: (load[j], j))
        load[to] += cost[i]
        share[to].append(i)
    return share


def makespan(specs, secs, cost, n, steal):
    share = partition(specs, cost, n)
    mine = {i: j for j, s in enumerate(share) for i in s}
    lists = []
    for j in range(n):
        others = sorted((i for i in range(len(specs)) if mine[i] != j), key=lambda i: -cost[i]) if steal else []
        lists.append(share[j] + others)
    t, pos, claimed = [0.0] * n, [0] * n, set()
    live = set(range(n))
    while live:
        j = min(live, key=lambda k: (t[k], k))
        while pos[j] < len(lists[j]) and lists[j][pos[j]] in claimed:
            pos[j] += 1
        if pos[j] == len(lists[j]):
            live.remove(j)
            continue
        i = lists[j][pos[j]]
        claimed.add(i)
        t[j] += secs[i]
    return max(t)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("source")
    ap.add_argument("--shards", type=int, nargs="+", default=[32])
    ap.add_argument("--max-horizon", type=int, default=20)
    a = ap.parse_args()
    if not os.path.exists(a.source) or any(n < 1 for n in a.shards):
        sys.exit(print(f"shard_estimate: {a.source!r} or --shards {a.shards} is invalid; expected a sweep folder or "
                       ".tar.xz and shard counts >= 1", file=sys.stderr) or 2)
    runs = run_seconds(a.source)
    if not runs:
        sys.exit(print(f"shard_estimate: no <strategy>/seed_<n>/episodes.csv in {a.source}", file=sys.stderr) or 2)
    # The order of the mains' specs: seed-major, strategies in the order of the paper's list.
    paper = ["none", "fixed1", "fixed2", "fixed3", "fixed5", "fixed10", "adaptive", "adaptive-unnorm"]
    rank = {s: k for k, s in enumerate(paper)}
    specs = sorted(runs, key=lambda r: (r[1], rank.get(r[0], len(paper)), r[0]))
    secs = [runs[s] for s in specs]
    cost = [estimated_cost(s[0], a.max_horizon) for s in specs]
    total = sum(secs)
    print(f"{len(specs)} runs, {total:.0f} s of compute, longest run {max(secs):.0f} s ({a.source})")
    print("| shards | lower bound max(total/N, longest) | shares only | shares + taking unclaimed runs |")
    print("|---|---|---|---|")
    for n in a.shards:
        bound = max(total / n, max(secs))
        print(f"| {n} | {bound:.0f} s | {makespan(specs, secs, cost, n, False):.0f} s | "
              f"{makespan(specs, secs, cost, n, True):.0f} s |")


if __name__ == "__main__":
    main()
