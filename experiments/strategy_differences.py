#!/usr/bin/env python3
"""Differences in mean return between pairs of strategies of a finished comparison folder.

Reads <out>/<strategy>/seed_<n>/episodes.csv, takes each seed's mean return over an episode
range, and for each pair a:b prints mean(a) - mean(b) across seeds with its 95% confidence
interval (Welch's t: unequal variances, Welch-Satterthwaite degrees of freedom) and the t
statistic. Seeds are the unit of replication; episodes within a run are not independent.

  python3 experiments/strategy_differences.py runs/paper_cartpole_20x200 \\
      --pairs none:adaptive,adaptive-unnorm:adaptive --episodes 160:200
  python3 experiments/strategy_differences.py runs/paper_cartpole_20x200 --ranges 0:5,10:20,20:200
  python3 experiments/strategy_differences.py --self-test

--ranges reads <out>/aggregate.csv instead and prints, per strategy and episode range, the mean
over the range of the across-seed means of return, horizon, model error and value error, and the
first episode whose across-seed mean return reaches --reach (default 190).
"""
import argparse
import csv
import glob
import math
import os
import statistics
import sys
import tempfile


def _betacf(a, b, x):
    # Continued fraction of the incomplete beta function (modified Lentz).
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        for num in (m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
                    -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-15:
            break
    return h


def _reg_inc_beta(a, b, x):
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1.0 - x) / b


def t_cdf(t, df):
    """P(T <= t) for Student's t with df (> 0, not necessarily integer) degrees of freedom."""
    tail = 0.5 * _reg_inc_beta(df / 2.0, 0.5, df / (df + t * t))
    return 1.0 - tail if t >= 0 else tail


def t_quantile(p, df):
    """The p-quantile (0.5 < p < 1) of Student's t, by bisection on t_cdf."""
    lo, hi = 0.0, 1.0
    while t_cdf(hi, df) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def welch(a, b):
    """mean(a) - mean(b), its 95% CI half-width, t statistic and Welch-Satterthwaite df."""
    va, vb = statistics.variance(a) / len(a), statistics.variance(b) / len(b)
    diff = statistics.mean(a) - statistics.mean(b)
    se = math.sqrt(va + vb)
    if se == 0.0:
        return diff, 0.0, math.inf if diff else 0.0, math.inf
    df = (va + vb) ** 2 / (va * va / (len(a) - 1) + vb * vb / (len(b) - 1)) if va * vb > 0 else \
        (len(a) - 1 if va > 0 else len(b) - 1)
    return diff, t_quantile(0.975, df) * se, diff / se, df


def per_seed_means(out, strategy, lo, hi):
    files = sorted(glob.glob(os.path.join(out, strategy, "seed_*", "episodes.csv")))
    if not files:
        sys.exit(f"strategy_differences: no runs of '{strategy}' under '{out}'; expected "
                 f"{out}/{strategy}/seed_<n>/episodes.csv")
    means = []
    for f in files:
        with open(f, newline="") as fh:
            returns = [float(r["return"]) for r in csv.DictReader(fh)]
        if len(returns) < hi:
            sys.exit(f"strategy_differences: '{f}' has {len(returns)} episodes; the range needs {hi}")
        means.append(statistics.mean(returns[lo:hi]))
    return means


def report(out, pairs, lo, hi):
    lines = [f"Episodes {lo}..{hi - 1}, per-seed mean return; difference a - b with 95% CI (Welch).", "",
             "| a | b | seeds | mean a | mean b | a - b | t | df |", "|---|---|---|---|---|---|---|---|"]
    means = {}  # a strategy in several pairs is read once
    for s in (s for pair in pairs for s in pair):
        if s not in means:
            means[s] = per_seed_means(out, s, lo, hi)
    for a, b in pairs:
        xa, xb = means[a], means[b]
        if len(xa) < 2 or len(xb) < 2:
            sys.exit(f"strategy_differences: '{a}' has {len(xa)} and '{b}' {len(xb)} runs; expected >= 2 each")
        diff, half, t, df = welch(xa, xb)
        lines.append(f"| {a} | {b} | {len(xa)}/{len(xb)} | {statistics.mean(xa):.1f} | {statistics.mean(xb):.1f} "
                     f"| {diff:+.1f} ± {half:.1f} | {t:.2f} | {df:.1f} |")
    return "\n".join(lines)


def parse_range(text):
    try:
        lo, hi = (int(v) for v in text.split(":"))
    except ValueError:
        sys.exit(f"strategy_differences: range '{text}' is not lo:hi; expected e.g. 160:200")
    if not 0 <= lo < hi:
        sys.exit(f"strategy_differences: range '{text}' is empty; expected 0 <= lo < hi")
    return lo, hi


def ranges_report(out, ranges, reach):
    path = os.path.join(out, "aggregate.csv")
    if not os.path.isfile(path):
        sys.exit(f"strategy_differences: '{path}' is missing; expected a finished comparison's aggregate.csv")
    by = {}
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            by.setdefault(r["strategy"], []).append(r)
    cols = ("return_mean", "horizon_mean", "model_error_mean", "value_error_mean")
    lines = ["Means over episode ranges of the across-seed means in aggregate.csv.", "",
             "| strategy | episodes | return | horizon | model error | value error |", "|---|---|---|---|---|---|"]
    for strategy, rows in by.items():
        for lo, hi in ranges:
            if len(rows) < hi:
                sys.exit(f"strategy_differences: '{strategy}' has {len(rows)} episodes; range {lo}:{hi} needs {hi}")
            cells = []
            for c in cols:
                vals = [float(r[c]) for r in rows[lo:hi]]
                vals = [v for v in vals if not math.isnan(v)]
                cells.append(f"{statistics.mean(vals):.4g}" if vals else "-")
            lines.append(f"| {strategy} | {lo}..{hi - 1} | " + " | ".join(cells) + " |")
    lines += ["", f"First episode whose across-seed mean return is >= {reach:g}:"]
    for strategy, rows in by.items():
        first = next((int(r["episode"]) for r in rows if float(r["return_mean"]) >= reach), None)
        lines.append(f"- {strategy}: {first if first is not None else 'never'}")
    return "\n".join(lines)


def self_test():
    # Quantiles from standard tables.
    for df, q in ((1, 12.7062), (2, 4.3027), (19, 2.0930), (38, 2.0244), (1000, 1.9623)):
        got = t_quantile(0.975, df)
        assert abs(got - q) < 2e-4, f"t_quantile(0.975, {df}) = {got}, expected {q}"
    assert abs(t_cdf(0.0, 5) - 0.5) < 1e-12
    # A folder with two strategies whose per-seed means are known.
    with tempfile.TemporaryDirectory() as d:
        for strategy, level in (("x", 10.0), ("y", 7.0)):
            for seed, noise in enumerate((-1.0, 0.0, 1.0, 2.0)):
                os.makedirs(os.path.join(d, strategy, f"seed_{seed}"))
                with open(os.path.join(d, strategy, f"seed_{seed}", "episodes.csv"), "w") as fh:
                    fh.write("episode,return\n")
                    for e in range(4):
                        fh.write(f"{e},{level + noise + (100 if e == 0 else 0)}\n")
        text = report(d, [("x", "y")], 1, 4)
        # Equal per-seed spreads (var 5/3 each): se = sqrt(5/6), df = 6, t = 3 / se.
        half = t_quantile(0.975, 6.0) * math.sqrt(5.0 / 6.0)
        expected = f"| x | y | 4/4 | 10.5 | 7.5 | +3.0 ± {half:.1f} | {3.0 / math.sqrt(5.0 / 6.0):.2f} | 6.0 |"
        assert expected in text, f"expected row {expected!r} in:\n{text}"
        with open(os.path.join(d, "aggregate.csv"), "w") as fh:
            fh.write("strategy,episode,return_mean,horizon_mean,model_error_mean,value_error_mean\n")
            for e, ret in enumerate((10, 20, 195, 30)):
                fh.write(f"x,{e},{ret},{e},nan,{e * 2}\n")
        text = ranges_report(d, [(0, 2), (1, 4)], 190)
        for row in ("| x | 0..1 | 15 | 0.5 | - | 1 |", "| x | 1..3 | 81.67 | 2 | - | 4 |", "- x: 2"):
            assert row in text, f"expected {row!r} in:\n{text}"
    print("strategy_differences self-test: ok")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", help="a finished comparison's output folder")
    ap.add_argument("--pairs", default="none:adaptive,none:fixed1,fixed5:fixed1,fixed10:fixed1,"
                    "adaptive-unnorm:adaptive,none:adaptive-unnorm,none:fixed5",
                    help="comma-separated a:b pairs of strategy labels")
    ap.add_argument("--episodes", default="0:200", help="episode range lo:hi (hi exclusive)")
    ap.add_argument("--ranges", help="comma-separated lo:hi episode ranges: summarize aggregate.csv instead")
    ap.add_argument("--reach", type=float, default=190.0, help="return level for --ranges' first-episode line")
    ap.add_argument("--self-test", action="store_true", help="check the statistics on known cases and exit")
    args = ap.parse_args()
    if args.self_test:
        self_test()
        return
    if not args.out or not os.path.isdir(args.out):
        sys.exit(f"strategy_differences: '{args.out}' is not a folder; expected a comparison's output folder")
    if args.ranges:
        print(ranges_report(args.out, [parse_range(r) for r in args.ranges.split(",")], args.reach))
        return
    lo, hi = parse_range(args.episodes)
    pairs = []
    for p in args.pairs.split(","):
        parts = p.split(":")
        if len(parts) != 2 or not all(parts):
            sys.exit(f"strategy_differences: pair '{p}' is not a:b; expected e.g. none:adaptive")
        pairs.append((parts[0], parts[1]))
    print(report(args.out, pairs, lo, hi))


if __name__ == "__main__":
    main()
