#!/usr/bin/env python3
"""Tables of docs/calibration.md from calibrate_rollout folders (standard library only).

    python3 experiments/calibration_report.py docs/results/calibration [name ...]
    python3 experiments/calibration_report.py --fill docs/calibration.md docs/results/calibration

Each folder (one env, agent and uncertainty source) holds calibration_steps.csv,
calibration_summary.csv and calibration_rows.csv with one block per (seed, snapshot episode).
Per snapshot episode the report gives, across seeds, the median of the per-seed means of the true
error e_h and of f's variance u_h at steps 1 and H, the mean per-seed Spearman rho(u_h, e_h) and how
many seeds' bootstrap intervals exclude 0, z^2, how often the adaptive test's stops were justified
by the true error, how the test's horizon compares with the oracle's per start state, and V's
calibration against the greedy policy's true return.
"""
import csv
import math
import os
import re
import statistics
import sys
from collections import defaultdict


def num(x):
    try:
        return float(x)
    except ValueError:
        return float("nan")


def finite(values):
    return [v for v in values if v == v]


def med(values):
    v = finite(values)
    return statistics.median(v) if v else float("nan")


def mean(values):
    v = finite(values)
    return statistics.mean(v) if v else float("nan")


def fmt(x, digits=3):
    if x != x:
        return "n/a"
    if x != 0 and (abs(x) < 1e-2 or abs(x) >= 1e4):
        return f"{x:.2e}"
    return f"{x:.{digits}g}"


def t95(df):
    """Two-sided 95% Student t quantile (df >= 1; 1.96 beyond the table)."""
    table = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145,
             2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042]
    return table[df - 1] if df <= len(table) else 1.96


def seeds_needed(diffs):
    """((z_0.975 + z_0.8) sd / |mean|)^2 rounded up, at least 2 (a spread needs two seeds): the
    normal-approximation sample size, which understates the seeds needed when it is small."""
    if len(diffs) < 2 or statistics.mean(diffs) == 0:
        return "n/a"
    return str(max(2, math.ceil(((1.96 + 0.84) * statistics.stdev(diffs) / abs(statistics.mean(diffs))) ** 2)))


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def excludes_zero(low, high):
    """+1 when the interval lies above 0, -1 below, 0 when it contains 0 or is undefined."""
    if low != low or high != high:
        return 0
    return 1 if low > 0 else (-1 if high < 0 else 0)


def report(folder, name):
    steps = read(os.path.join(folder, "calibration_steps.csv"))
    summary = read(os.path.join(folder, "calibration_summary.csv"))
    rows = read(os.path.join(folder, "calibration_rows.csv"))
    by = defaultdict(list)  # (episode, step) -> per-seed rows
    for r in steps:
        by[(int(r["episode"]), int(r["step"]))].append(r)
    episodes = sorted({e for e, _ in by})
    h_max = max(s for _, s in by)
    seeds = sorted({int(r["seed"]) for r in steps})
    out = [f"### {name}", "",
           f"{len(seeds)} seeds ({', '.join(map(str, seeds))}), H = {h_max}. Medians across seeds of the per-seed means; "
           "rho: mean across seeds of Spearman's rho(u_h, e_h) over start states, with the number of seeds whose 95% "
           "bootstrap interval lies above 0 (below 0).", "",
           "| episode | e_1 | u_1 | z2_1 | rho_1 (>0 / <0) | e_H | u_H | z2_H | rho_H (>0 / <0) | stops justified | "
           "test vs oracle horizon (mean) | test longer / shorter / equal | V: rho(var, err) (>0 / <0) | V: err / var (median) |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for e in episodes:
        def cells(h):
            rs = by.get((e, h), [])
            rho = [num(r["spearman"]) for r in rs]
            signs = [excludes_zero(num(r["spearman_low"]), num(r["spearman_high"])) for r in rs]
            return (fmt(med([num(r["true_error_mean"]) for r in rs])), fmt(med([num(r["model_var_mean"]) for r in rs])),
                    fmt(med([num(r["z2_mean"]) for r in rs])),
                    f"{fmt(mean(rho), 2)} ({signs.count(1)} / {signs.count(-1)})")
        stops = sum(int(r["stops"]) for (ep, _), rs in by.items() if ep == e for r in rs)
        just = sum(int(r["stops_justified"]) for (ep, _), rs in by.items() if ep == e for r in rs)
        sm = [r for r in summary if int(r["episode"]) == e]
        rule = mean([num(r["rule_horizon_mean"]) for r in sm])
        oracle = mean([num(r["oracle_horizon_mean"]) for r in sm])
        rr = [r for r in rows if int(r["episode"]) == e]
        longer = sum(int(r["rule_horizon"]) > int(r["oracle_horizon"]) for r in rr)
        shorter = sum(int(r["rule_horizon"]) < int(r["oracle_horizon"]) for r in rr)
        vs = [excludes_zero(num(r["value_spearman_low"]), num(r["value_spearman_high"])) for r in sm]
        n = max(len(rr), 1)
        out.append(f"| {e} | {' | '.join(cells(1))} | {' | '.join(cells(h_max))} | "
                   f"{just} of {stops} ({fmt(100 * just / stops, 3) if stops else 'n/a'}%) | {fmt(rule)} vs {fmt(oracle)} | "
                   f"{100 * longer / n:.0f}% / {100 * shorter / n:.0f}% / {100 * (len(rr) - longer - shorter) / n:.0f}% | "
                   f"{fmt(mean([num(r['value_spearman']) for r in sm]), 2)} ({vs.count(1)} / {vs.count(-1)}) | "
                   f"{fmt(med([num(r['value_ratio_median']) for r in sm]))} |")
    # Per seed: the test's mean horizon minus the oracle's, averaged over the snapshots, and the
    # interval across seeds (Student t; the seeds are the independent replicates, not the snapshots).
    diffs = []
    for sd in seeds:
        d = [num(r["rule_horizon_mean"]) - num(r["oracle_horizon_mean"]) for r in summary if int(r["seed"]) == sd]
        diffs.append(mean(d))
    earlier = sum(1 for r in summary if num(r["rule_horizon_mean"]) < num(r["oracle_horizon_mean"]))
    m = mean(diffs)
    half = t95(len(diffs) - 1) * statistics.stdev(diffs) / len(diffs) ** 0.5 if len(diffs) > 1 else float("nan")
    out += ["", f"Test minus oracle horizon, per seed (mean over its {len(episodes)} snapshots): "
            f"{', '.join(fmt(d) for d in diffs)}; mean {fmt(m)}, 95% t interval across seeds "
            f"[{fmt(m - half)}, {fmt(m + half)}]; seeds a difference of this size would need (one-sample, 5% two-sided, "
            f"80% power, this spread): {seeds_needed(diffs)}; the test's mean horizon is below the oracle's in {earlier} of "
            f"{len(summary)} snapshots."]
    # The step profile of the last snapshot.
    last = episodes[-1]
    out += ["", f"Step profile at episode {last} (medians across seeds; ratio: median over start states of e_h / u_h):", "",
            "| h | e_h | u_h | w_h | e_h / u_h | rho_h |", "|---|---|---|---|---|---|"]
    for h in range(1, h_max + 1):
        rs = by.get((last, h), [])
        out.append(f"| {h} | {fmt(med([num(r['true_error_mean']) for r in rs]))} | {fmt(med([num(r['model_var_mean']) for r in rs]))} | "
                   f"{fmt(med([num(r['value_var_mean']) for r in rs]))} | {fmt(med([num(r['ratio_median']) for r in rs]))} | "
                   f"{fmt(mean([num(r['spearman']) for r in rs]), 2)} |")
    return "\n".join(out) + "\n"


def fill(doc, root):
    """Replaces every block between `<!-- calibration:NAME -->` and `<!-- /calibration -->` in `doc`
    with the tables of folder NAME under `root` (written atomically)."""
    text = open(doc).read()
    pattern = re.compile(r"(<!-- calibration:(\S+) -->\n).*?(<!-- /calibration -->)", re.S)

    def tables(m):
        body = report(os.path.join(root, m.group(2)), m.group(2)).split("\n", 2)[2]  # without the heading
        return m.group(1) + body + m.group(3)

    new, n = pattern.subn(tables, text)
    if n == 0:
        sys.exit(f"calibration_report.py: '{doc}' has no <!-- calibration:NAME --> block")
    tmp = doc + ".tmp"
    with open(tmp, "w") as f:
        f.write(new)
    os.replace(tmp, doc)


def main():
    args = sys.argv[1:]
    doc = None
    if len(args) >= 2 and args[0] == "--fill":
        doc, args = args[1], args[2:]
    if not args:
        sys.exit("usage: calibration_report.py [--fill DOC] <folder of calibrate_rollout outputs> [name ...]")
    root = args[0]
    if doc:
        fill(doc, root)
        return
    names = args[1:] or sorted(d for d in os.listdir(root) if os.path.isfile(os.path.join(root, d, "calibration_steps.csv")))
    if not names:
        sys.exit(f"calibration_report.py: no calibrate_rollout outputs (calibration_steps.csv) under '{root}'")
    print("\n".join(report(os.path.join(root, n), n) for n in names))


if __name__ == "__main__":
    main()
