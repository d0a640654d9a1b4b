#!/usr/bin/env python3
"""Per-seed evidence for pairs of strategies: how many seeds each side wins, paired by seed index.
  python3 experiments/paired_seeds.py PER_RUN_METRICS.csv --pairs A:B[,C:D...] [--metric auc]
      [--split S]
Reads the per_run_metrics.csv that strategy_differences.py --report --write writes (columns
strategy, seed and the metric) and prints, per pair a:b, over the seeds both strategies have a run
of (a diverged run is absent from the file, so its seed drops out of the pair): the seeds paired,
the seeds with a < b, a = b and a > b, the mean of a - b over them and, with --split S, over the
seeds < S and >= S (two halves of a study's blocks), and the exact two-sided sign test p of the
wins (ties left out). The sign test is per pair and not corrected for the number of pairs: the
counts are descriptive, what a mean hides, beside the report's corrected tests. A label may hold
':' itself (random-stop:mean=1.31): a pair is cut at the one ':' whose two sides are both
strategies in the file. Bad input exits 2 naming the value, with nothing on stdout. Plain
Python 3, standard library only.

  python3 experiments/paired_seeds.py docs/results/study_cartpole_v1/report/defaults/per_run_metrics.csv \\
      --pairs adaptive:none,adaptive:random-stop:mean=1.31 --split 20
"""
import csv
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cli_types  # noqa: E402


def read_metric(path, metric):
    """{strategy: {seed: value}} of column `metric`, strategies in the file's order."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = {"strategy", "seed", metric} - set(reader.fieldnames or [])
        if missing:
            raise ValueError(f"{path} lacks the columns {', '.join(sorted(missing))}; expected a per_run_metrics.csv"
                             " with the --metric column")
        per = {}
        for r in reader:
            v = float(r[metric])
            if not math.isfinite(v):
                raise ValueError(f"{r['strategy']} seed {r['seed']} has {metric} {r[metric]}; expected a finite number")
            seed = int(r["seed"])
            if seed in per.setdefault(r["strategy"], {}):
                raise ValueError(f"{r['strategy']} has seed {seed} twice in {path}; expected one run per seed")
            per[r["strategy"]][seed] = v
    return per


def cut_pairs(text, known):
    """[(a, b)] from 'a:b,c:d', each cut at the one ':' whose sides are both in known."""
    pairs = []
    for p in text.split(","):
        cuts = [i for i, ch in enumerate(p) if ch == ":" and p[:i] in known and p[i + 1:] in known]
        if len(cuts) != 1:
            raise ValueError(f"pair '{p}' is not a:b of two strategies in the file"
                             f"{' (it has more than one reading)' if cuts else ''}; expected two of {', '.join(known)}")
        pairs.append((p[:cuts[0]], p[cuts[0] + 1:]))
    return pairs


def sign_test(wins, losses):
    """Exact two-sided binomial p of wins against losses at 1/2 (1 when both are 0)."""
    n, k = wins + losses, min(wins, losses)
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n)


def paired(per, a, b, split):
    """(seeds, a < b, a = b, a > b, mean a - b, mean below split, mean at or above split, sign p)."""
    seeds = sorted(set(per[a]) & set(per[b]))
    d = {s: per[a][s] - per[b][s] for s in seeds}
    less = sum(1 for s in seeds if d[s] < 0)
    ties = sum(1 for s in seeds if d[s] == 0)

    def mean(ss):
        return sum(d[s] for s in ss) / len(ss) if ss else math.nan
    lo = [s for s in seeds if split is not None and s < split]
    hi = [s for s in seeds if split is not None and s >= split]
    return (len(seeds), less, ties, len(seeds) - less - ties, mean(seeds), mean(lo), mean(hi),
            sign_test(len(seeds) - less - ties, less))


def main(argv=None):
    ap = cli_types.parser("paired_seeds", __doc__)
    ap.add_argument("metrics", metavar="PER_RUN_METRICS.csv")
    ap.add_argument("--pairs", required=True, action=cli_types.Once, help="a:b[,c:d...]")
    ap.add_argument("--metric", default="auc", action=cli_types.Once, help="a column of the file (default auc)")
    ap.add_argument("--split", type=cli_types.count(1), default=None, action=cli_types.Once,
                    help="also the means over seeds < S and >= S")
    args = ap.parse_args(argv)
    try:
        per = read_metric(args.metrics, args.metric)
        pairs = cut_pairs(args.pairs, list(per))
        rows = []
        for a, b in pairs:
            r = paired(per, a, b, args.split)
            if r[0] == 0:
                raise ValueError(f"pair '{a}:{b}' has no seed that both strategies ran; expected runs of the same seeds")
            rows.append((a, b, r))
    except (OSError, ValueError) as e:
        print(f"paired_seeds: {e}", file=sys.stderr)
        sys.exit(2)
    halves = f" | mean, seeds < {args.split} | mean, seeds >= {args.split}" if args.split is not None else ""
    print(f"| a - b ({args.metric}) | seeds | a < b | a = b | a > b | mean a - b{halves} | sign test p (uncorrected) |")
    print("|---|---|---|---|---|---|" + ("---|---|" if halves else "") + "---|")
    for a, b, (n, less, ties, more, m, m_lo, m_hi, p) in rows:
        h = f" | {m_lo:.1f} | {m_hi:.1f}" if halves else ""
        print(f"| {a} - {b} | {n} | {less} | {ties} | {more} | {m:.1f}{h} | {p:.2g} |")


if __name__ == "__main__":
    main()
