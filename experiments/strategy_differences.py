#!/usr/bin/env python3
"""Statistics of a finished comparison folder: differences between strategies, robust
aggregates with bootstrap intervals, corrected pairwise tests and per-seed summaries.

Reads <out>/<strategy>/seed_<n>/episodes.csv (and <out>/aggregate.csv for --ranges). Seeds are
the unit of replication everywhere; episodes within a run are not independent. Plain Python 3,
standard library only. Bad inputs exit 2 with a message naming the value and what was expected,
before anything is written.

Default mode: for each pair a:b, mean(a) - mean(b) across seeds of each seed's mean return over
--episodes, with its 95% confidence interval (Welch's t: unequal variances, Welch-Satterthwaite
degrees of freedom) and the t statistic.

  python3 experiments/strategy_differences.py runs/paper_cartpole_20x200 \\
      --pairs none:adaptive,adaptive-unnorm:adaptive --episodes 160:200

--ranges reads <out>/aggregate.csv instead and prints, per strategy and episode range, the mean
over the range of the across-seed means of return, horizon, model error and value error, and the
first episode whose across-seed mean return reaches --reach (default 190).

  python3 experiments/strategy_differences.py runs/paper_cartpole_20x200 --ranges 0:5,10:20,20:200

--report: per-run metrics, aggregates and corrected tests, as markdown on stdout.
  * Per-run metrics: AUC (mean return over all episodes), last 20% (mean return over the last
    fifth of the episodes), and episodes to threshold (the first episode whose trailing
    --window-episode mean return, default 10, is >= --threshold, default 195; runs that never
    get there are censored at the run length, counted and shown, never dropped). Every run of
    the folder must have the same number of episodes.
  * Per strategy: interquartile mean (IQM, Agarwal et al. 2021: the mean of the middle 50% of
    runs; a boundary run counts with the fraction of it inside the middle half when the run
    count is not a multiple of 4, so this differs from scipy's trim_mean, which rliable uses,
    only then) with a 95% percentile-bootstrap interval, runs resampled within each
    strategy (the stratified bootstrap with one task); --bootstrap-reps resamples (default
    2000) from random.Random seeded by --seed and the statistic's name, so an interval does not
    depend on which other strategies or pairs were requested. A censored run counts as +inf
    episodes to threshold: the IQM stays finite while no more than a quarter is censored.
    Compute cost: the median [min, max] over runs of wall milliseconds per env step (each
    run's wall_seconds over its lengths; "-" when episodes.csv has no such columns).
  * Per pair a:b, on AUC and on last 20%: the Welch difference of means with its 95% interval;
    the probability of improvement P(a > b) (the Mann-Whitney U / (n m), ties counted 1/2) with
    its 95% bootstrap interval (per pair, not corrected); the two-sided Welch p; Holm's
    step-down adjusted p over the m pairs of that metric (--holm-family all: over all m = pairs
    x 2 tests at once); a verdict, "a > b" or "a < b" when the adjusted p is below 0.05,
    otherwise "not distinguishable at <n> seeds"; and the seeds per arm needed to detect the
    observed difference and the --detect difference (default 2) at the Bonferroni alpha
    0.05/m (Holm's first, most conservative step), power 0.8, two-sided, from the pooled
    per-seed SD, shown as "t (z)": z is the normal approximation
    n = 2 (z_{1-alpha/2} + z_{0.8})^2 sd^2 / d^2, t the same with Student-t quantiles at
    2n - 2 degrees of freedom, iterated to a fixed point.
  * Performance profiles: the fraction of each strategy's runs whose AUC (last 20%) is > tau
    over a grid of tau.
  * --ceiling V: per pair, the runs of each strategy whose last 20% is at V (every episode of the
    last fifth at the return ceiling), compared by a two-sided Fisher exact test, Holm over the pairs.
  --write DIR (an existing folder) also writes, each atomically, statistics.md (the report),
  per_run_metrics.csv, performance_profile_auc.csv, performance_profile_last20.csv and, when
  gnuplot is on PATH, performance_profiles.png.

  python3 experiments/strategy_differences.py runs/paper_cartpole_20x200 --report \\
      --threshold 195 --window 10 --detect 2 --write runs/paper_cartpole_20x200

--per-seed S1[,S2...]: per-seed summaries of episodes.csv columns (--columns, default return)
over --ranges, nan values skipped: one row per seed with its mean over each range, then the
mean, median and IQM over seeds, the share of the seeds' sum held by the top quarter of seeds,
and the number of seeds above (and above twice) their value in the previous range; the
across-seed Pearson r and Spearman rho (each with its two-sided p from t with n - 2 df) between
every two columns in each range; with --split COL:V, per seed and range, the episodes with
COL < V against those with COL >= V (counts and means of the other columns), pooled over seeds,
and the within-seed differences (< minus >=) summarized over the seeds that have both.

  python3 experiments/strategy_differences.py runs/paper_cartpole_20x200 --per-seed adaptive \\
      --columns return,mean_horizon --ranges 100:200 --split return:200

--self-test checks every statistic against known answers and exits.
"""
import argparse
import bisect
import csv
import glob
import io
import math
import os
import random
import re
import shutil
import statistics
import subprocess
import sys
import tempfile

EXIT_BAD_INPUT = 2
ALPHA = 0.05
POWER = 0.8
LAST_FRACTION = 0.2
# Reported per-run metrics: (key, title). Pairwise tests and profiles use the first two only:
# episodes to threshold is censored, so neither a mean nor a t test applies to it.
METRICS = (("auc", "AUC (all episodes)"), ("last20", "last 20%"), ("reach", "episodes to threshold"))
TESTED = ("auc", "last20")
# The colours of experiments/plot_paper_cartpole.gp, so a strategy looks the same in every figure.
COLORS = {"none": "#000000", "fixed1": "#1f77b4", "fixed2": "#17becf", "fixed3": "#2ca02c", "fixed5": "#ff7f0e",
          "fixed10": "#8c564b", "adaptive": "#d62728", "adaptive-unnorm": "#9467bd"}
# Arms without a colour of their own (other rules, labels with options) take these in order, drawn
# dashed, so that they never share a colour with the arms above or with each other (up to 10).
EXTRA_COLORS = ("#e377c2", "#7f7f7f", "#bcbd22", "#00008b", "#008080", "#ff1493", "#8b0000", "#4b0082",
                "#daa520", "#6b8e23")


def line_styles(strategies):
    """{strategy: gnuplot line style}: COLORS' solid colours, else EXTRA_COLORS dashed, in order
    (gnuplot's own colours beyond those)."""
    styles, extra = {}, 0
    for s in strategies:
        if s in COLORS:
            styles[s] = f"lc rgb '{COLORS[s]}'"
        elif extra < len(EXTRA_COLORS):
            styles[s] = f"lc rgb '{EXTRA_COLORS[extra]}' dt 2"
            extra += 1
        else:
            styles[s] = "dt 3"
    return styles


class BadInput(Exception):
    """An input the user can fix; main() turns it into exit status 2."""


def die(message):
    raise BadInput(message)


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


def normal_cdf(x):
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


def normal_quantile(p):
    """The p-quantile (0 < p < 1) of the standard normal: Acklam's rational approximation
    (relative error < 1.2e-9), then one Halley step on erfc to reach double precision."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"normal_quantile: p = {p}, expected 0 < p < 1")
    a = (-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
         1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00)
    b = (-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
         6.680131188771972e+01, -1.328068155288572e+01)
    c = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
         -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00)
    d = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00, 3.754408661907416e+00)
    lo = 0.02425
    if p < lo or p > 1.0 - lo:
        q = math.sqrt(-2.0 * math.log(p if p < lo else 1.0 - p))
        x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / \
            ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
        x = x if p < lo else -x
    else:
        q = p - 0.5
        r = q * q
        x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q / \
            (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    e = normal_cdf(x) - p
    u = e * math.sqrt(2.0 * math.pi) * math.exp(x * x / 2.0)
    return x - u / (1.0 + x * u / 2.0)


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


def welch_p(a, b):
    """Two-sided p of Welch's t test of mean(a) = mean(b)."""
    _, _, t, df = welch(a, b)
    if math.isinf(t):  # both samples constant and different: no overlap at all
        return 0.0
    if t == 0.0:
        return 1.0
    return min(1.0, 2.0 * t_cdf(-abs(t), df))


def holm(pvalues):
    """Holm's step-down adjusted p-values, in the order given."""
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: pvalues[i])
    adjusted, running = [0.0] * m, 0.0
    for rank, i in enumerate(order):
        # The max keeps the adjusted values monotone in the raw ones, as the step-down requires.
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adjusted[i] = running
    return adjusted


def fisher_exact(ka, na, kb, nb):
    """Two-sided Fisher exact p of ka successes in na against kb in nb: the probability, with the
    margins fixed, of every table no more likely than the observed one (R's fisher.test)."""
    n, k = na + nb, ka + kb

    def prob(x):
        return math.comb(na, x) * math.comb(nb, k - x) / math.comb(n, k)

    probs = [prob(x) for x in range(max(0, k - nb), min(na, k) + 1)]
    observed = prob(ka)
    # The relative tolerance keeps tables of equal probability (rounded differently) in the tail.
    return min(1.0, sum(q for q in probs if q <= observed * (1 + 1e-7)))


def pooled_sd(a, b):
    return math.sqrt(((len(a) - 1) * statistics.variance(a) + (len(b) - 1) * statistics.variance(b))
                     / (len(a) + len(b) - 2))


def seeds_needed(sd, d, alpha=ALPHA, power=POWER):
    """Seeds per arm for a two-sided two-sample test at alpha to detect a difference d with the
    given power when the per-seed SD is sd: (Student-t corrected, normal approximation); inf
    when d is 0. At least 2: a variance needs two runs."""
    if d == 0.0:
        return math.inf, math.inf
    if sd == 0.0:
        return 2, 2
    ratio = (sd / d) ** 2
    n_z = 2.0 * (normal_quantile(1.0 - alpha / 2.0) + normal_quantile(power)) ** 2 * ratio
    n = max(2, math.ceil(n_z))
    # t quantiles grow as n shrinks, so the fixed point is at or above the normal answer; the
    # iteration is monotone from there and stops within a few steps.
    for _ in range(100):
        df = 2.0 * n - 2.0
        nxt = max(2, math.ceil(2.0 * (t_quantile(1.0 - alpha / 2.0, df) + t_quantile(power, df)) ** 2 * ratio))
        if nxt == n:
            break
        n = nxt
    return n, max(2, math.ceil(n_z))


def iqm(values):
    """Interquartile mean: the mean over the middle half [n/4, 3n/4] of the sorted values, run i
    covering [i, i+1), so boundary runs count with the fraction of them inside."""
    s = sorted(values)
    n = len(s)
    lo, hi = n / 4.0, 3.0 * n / 4.0
    total = 0.0
    for i, v in enumerate(s):
        w = min(i + 1.0, hi) - max(float(i), lo)
        if w > 0.0:  # skipping zero weights keeps an inf outside the middle half from making nan
            total += w * v
    return total / (hi - lo)


def percentile(sorted_values, q):
    """The q-quantile of sorted values, linear between order statistics (numpy's default)."""
    h = (len(sorted_values) - 1) * q
    k = math.floor(h)
    lo = sorted_values[k]
    if k + 1 >= len(sorted_values):
        return lo
    hi, frac = sorted_values[k + 1], h - k
    # Equal neighbours and exact hits return the value itself, so infinities stay inf, not nan.
    return lo if frac == 0.0 or lo == hi else lo + frac * (hi - lo)


def bootstrap_ci(samples, stat, reps, rng, level=0.95):
    """Percentile-bootstrap interval of stat(*samples), each sample (a strategy's, or a task's,
    runs) resampled with replacement independently of the others: the stratified bootstrap."""
    values = sorted(stat(*[rng.choices(s, k=len(s)) for s in samples]) for _ in range(reps))
    return percentile(values, (1.0 - level) / 2.0), percentile(values, (1.0 + level) / 2.0)


def prob_improvement(x, y):
    """P(X > Y) for X drawn from x and Y from y, ties counted 1/2: Mann-Whitney U / (n m)."""
    ys = sorted(y)
    wins = 0.0
    for v in x:
        below, upto = bisect.bisect_left(ys, v), bisect.bisect_right(ys, v)
        wins += below + 0.5 * (upto - below)
    return wins / (len(x) * len(ys))


def profile(values, taus):
    """Fraction of values > tau for each tau."""
    return [sum(v > tau for v in values) / len(values) for tau in taus]


def ranks(values):
    """Ranks from 1, ties given their average rank."""
    order = sorted(range(len(values)), key=lambda i: values[i])
    out = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            out[order[k]] = (i + j) / 2.0 + 1.0
        i = j + 1
    return out


def pearson(x, y):
    """Pearson's r and its two-sided p (t = r sqrt((n-2)/(1-r^2)), n-2 df); nan if undefined."""
    n = len(x)
    if n < 3:
        return math.nan, math.nan
    mx, my = statistics.mean(x), statistics.mean(y)
    sxy = math.fsum((a - mx) * (b - my) for a, b in zip(x, y))
    sxx, syy = math.fsum((a - mx) ** 2 for a in x), math.fsum((b - my) ** 2 for b in y)
    if sxx == 0.0 or syy == 0.0:
        return math.nan, math.nan
    r = max(-1.0, min(1.0, sxy / math.sqrt(sxx * syy)))
    if abs(r) == 1.0:
        return r, 0.0
    t = r * math.sqrt((n - 2) / (1.0 - r * r))
    return r, min(1.0, 2.0 * t_cdf(-abs(t), n - 2))


def spearman(x, y):
    """Spearman's rho and its two-sided p by the same t approximation (fair from n ~ 10)."""
    return pearson(ranks(x), ranks(y))


def finite_mean(values):
    vals = [v for v in values if not math.isnan(v)]
    return statistics.mean(vals) if vals else math.nan


def _chmod_as_new_file(path):
    # mkstemp creates 0600; the files are meant to be shared (and committed) like any other.
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


def write_atomic(path, text):
    """Write text to path through a temporary file in the same folder and os.replace, so a
    reader never sees half a file and an interrupted run leaves the old one."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix="." + os.path.basename(path) + ".", suffix=".tmp")
    try:
        _chmod_as_new_file(tmp)
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _seed_number(path):
    m = re.search(r"seed_(\d+)$", os.path.basename(os.path.dirname(path)))
    return int(m.group(1)) if m else -1


def load_runs(out, strategy, columns=("return",)):
    """[(seed, {column: [float per episode]})] of a strategy's runs, in seed order."""
    files = sorted(glob.glob(os.path.join(out, strategy, "seed_*", "episodes.csv")), key=_seed_number)
    if not files:
        die(f"no runs of '{strategy}' under '{out}'; expected {out}/{strategy}/seed_<n>/episodes.csv")
    runs = []
    for f in files:
        with open(f, newline="") as fh:
            reader = csv.DictReader(fh)
            missing = [c for c in columns if c not in (reader.fieldnames or [])]
            if missing:
                die(f"'{f}' has no column '{missing[0]}'; expected one of {', '.join(reader.fieldnames or [])}")
            cols = {c: [] for c in columns}
            for line, row in enumerate(reader, start=2):
                for c in columns:
                    try:
                        cols[c].append(float(row[c]))
                    except (TypeError, ValueError):
                        die(f"'{f}' line {line}: column '{c}' is '{row[c]}'; expected a number")
        runs.append((_seed_number(f), cols))
    return runs


def ms_per_env_step(path):
    """Wall milliseconds per env step of one run (its episodes' wall_seconds over their lengths),
    or None when its episodes.csv has no wall_seconds or length column (or no steps)."""
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if not {"wall_seconds", "length"} <= set(reader.fieldnames or []):
            return None
        wall = steps = 0.0
        for line, row in enumerate(reader, start=2):
            try:
                wall += float(row["wall_seconds"])
                steps += float(row["length"])
            except (TypeError, ValueError):
                die(f"'{path}' line {line}: wall_seconds '{row['wall_seconds']}' or length '{row['length']}'; "
                    f"expected numbers")
    return 1000.0 * wall / steps if steps > 0 else None


def per_seed_means(out, strategy, lo, hi):
    means = []
    for seed, cols in load_runs(out, strategy):
        returns = cols["return"]
        if len(returns) < hi:
            f = os.path.join(out, strategy, f"seed_{seed}", "episodes.csv")
            die(f"'{f}' has {len(returns)} episodes; the range needs {hi}")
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
            die(f"'{a}' has {len(xa)} and '{b}' {len(xb)} runs; expected >= 2 each")
        diff, half, t, df = welch(xa, xb)
        lines.append(f"| {a} | {b} | {len(xa)}/{len(xb)} | {statistics.mean(xa):.1f} | {statistics.mean(xb):.1f} "
                     f"| {diff:+.1f} ± {half:.1f} | {t:.2f} | {df:.1f} |")
    return "\n".join(lines)


def parse_range(text):
    try:
        lo, hi = (int(v) for v in text.split(":"))
    except ValueError:
        die(f"range '{text}' is not lo:hi; expected e.g. 160:200")
    if not 0 <= lo < hi:
        die(f"range '{text}' is empty; expected 0 <= lo < hi")
    return lo, hi


def parse_pairs(text, known=()):
    """a:b pairs. Labels may hold ':' themselves (random-stop:mean=2.5): a pair is cut at the one
    ':' whose two sides are both strategies in `known` (the folder's), else at its only ':'."""
    pairs = []
    for p in text.split(","):
        cuts = [i for i, ch in enumerate(p) if ch == ":" and p[:i] in known and p[i + 1:] in known]
        if len(cuts) > 1:
            die(f"pair '{p}' can be cut into two strategies in more than one way; expected a:b with one reading")
        if cuts:
            pairs.append((p[:cuts[0]], p[cuts[0] + 1:]))
            continue
        parts = p.split(":")
        if len(parts) != 2 or not all(parts):
            die(f"pair '{p}' is not a:b; expected e.g. none:adaptive (labels of strategies in the folder)")
        pairs.append((parts[0], parts[1]))
    return pairs


def ranges_report(out, ranges, reach):
    path = os.path.join(out, "aggregate.csv")
    if not os.path.isfile(path):
        die(f"'{path}' is missing; expected a finished comparison's aggregate.csv")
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
                die(f"'{strategy}' has {len(rows)} episodes; range {lo}:{hi} needs {hi}")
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


# --- --report ---------------------------------------------------------------------------------

def strategies_in(out):
    """Strategy folders with at least one run, in the order of the runners' tables: none, the
    fixed horizons by H, then the rest by name (numbers compared as numbers)."""
    found = [d for d in os.listdir(out) if glob.glob(os.path.join(out, d, "seed_*", "episodes.csv"))]
    natural = lambda s: [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", s)]
    group = lambda s: 0 if s == "none" else 1 if re.fullmatch(r"fixed\d+", s) else 2
    return sorted(found, key=lambda s: (group(s), natural(s)))


def last_start(n):
    return n - max(1, round(n * LAST_FRACTION))


def run_metrics(returns, threshold, window):
    """AUC, last-20% mean and the first episode whose trailing window mean is >= threshold
    (None: censored, the run never got there)."""
    n = len(returns)
    reach = next((e for e in range(window - 1, n)
                  if math.fsum(returns[e - window + 1:e + 1]) / window >= threshold), None)
    return {"auc": statistics.mean(returns), "last20": statistics.mean(returns[last_start(n):]), "reach": reach}


def _fmt(v, digits=1):
    return "censored" if v == math.inf else f"{v:.{digits}f}"


def _fmt_seeds(n):
    return "inf" if n == math.inf else str(n)


def _verdict(a, b, diff, padj, na, nb):
    """The report's verdict cell of pair a:b: its direction at Holm p < ALPHA, else the seeds."""
    if padj < ALPHA:
        return f"{a} > {b}" if diff > 0 else f"{a} < {b}"
    return f"not distinguishable at {na if na == nb else f'{na}/{nb}'} seeds"


def _rng(seed, *names):
    # A generator per statistic, seeded by its name: an interval is the same whatever else the
    # command asked for.
    return random.Random(":".join([str(seed)] + [str(n) for n in names]))


def build_report(out, pairs, threshold, window, reps, seed, detect, family="metric", grid=201, ceiling=None):
    """(markdown, {file name: text}, the strategies in table order): everything computed and
    checked before anything is written."""
    available = strategies_in(out)
    if not available:
        die(f"'{out}' holds no runs; expected {out}/<strategy>/seed_<n>/episodes.csv")
    for a, b in pairs:
        for s in (a, b):
            if s not in available:
                die(f"strategy '{s}' of pair '{a}:{b}' has no runs under '{out}'; expected one of "
                    f"{', '.join(available)}")
        if a == b:
            die(f"pair '{a}:{b}' compares a strategy with itself; expected two different strategies")
    runs, metrics, episodes = {}, {}, None
    for s in available:
        runs[s] = load_runs(out, s)
        for sd, cols in runs[s]:
            n = len(cols["return"])
            f = os.path.join(out, s, f"seed_{sd}", "episodes.csv")
            if n == 0:
                die(f"'{f}' has no episodes; expected a finished run")
            if episodes is None:
                episodes, first = n, f
            if n != episodes:
                die(f"'{f}' has {n} episodes and '{first}' {episodes}; expected every run of the same length")
        if window > episodes:
            die(f"--window {window} is longer than the runs ({episodes} episodes); expected 1..{episodes}")
        metrics[s] = [run_metrics(cols["return"], threshold, window) for _, cols in runs[s]]
        for (sd, _), m in zip(runs[s], metrics[s]):
            m["ms_per_step"] = ms_per_env_step(os.path.join(out, s, f"seed_{sd}", "episodes.csv"))
    for s in (s for pair in pairs for s in pair):
        if len(metrics[s]) < 2:
            die(f"'{s}' has {len(metrics[s])} run; expected >= 2 for a variance")
    value = lambda s, k: [math.inf if m[k] is None else float(m[k]) for m in metrics[s]]
    ls = last_start(episodes)
    md = [f"Per-run metrics over {episodes} episodes: AUC = mean return over all episodes; last 20% = "
          f"mean return over episodes {ls}..{episodes - 1}; episodes to threshold = first episode whose "
          f"trailing {window}-episode mean return is >= {threshold:g} (runs that never reach it are "
          f"censored: +inf). IQM = interquartile mean over runs; [ ] = 95% stratified percentile-bootstrap "
          f"interval, {reps} resamples, seed {seed}. ms / env step: median over runs [min, max] of "
          f"each run's wall time per env step, learning included (the load of the machine the runs "
          f"shared is in it).", "",
          "| strategy | runs | IQM AUC | IQM last 20% | reached threshold | IQM episodes to threshold "
          "| median episodes to threshold | ms / env step |",
          "|---|---|---|---|---|---|---|---|"]
    for s in available:
        cells = []
        for k, _ in METRICS:
            v = value(s, k)
            lo, hi = bootstrap_ci([v], iqm, reps, _rng(seed, "iqm", k, s))
            cells.append(f"{_fmt(iqm(v))} [{_fmt(lo)}, {_fmt(hi)}]")
        reach = value(s, "reach")
        reached = sum(v != math.inf for v in reach)
        cost = [m["ms_per_step"] for m in metrics[s] if m["ms_per_step"] is not None]
        cost_cell = (f"{statistics.median(cost):.2f} [{min(cost):.2f}, {max(cost):.2f}]" if len(cost) == len(reach)
                     else "-")
        md.append(f"| {s} | {len(reach)} | {cells[0]} | {cells[1]} | {reached}/{len(reach)} | {cells[2]} "
                  f"| {_fmt(statistics.median(reach))} | {cost_cell} |")
    tested = [(k, title) for k, title in METRICS if k in TESTED]
    m = len(pairs) * (len(tested) if family == "all" else 1)
    alpha_m = ALPHA / m
    over = f"all {m} tests (every pair on every metric)" if family == "all" else f"the {m} pairs of the metric"
    md += ["", f"Pairs a:b. a - b: difference of means with Welch's 95% interval. P(a > b): probability "
           f"of improvement (ties 1/2) with its 95% bootstrap interval (per pair, not corrected). p: "
           f"two-sided Welch; Holm p: adjusted over {over}; verdict at Holm p < {ALPHA:g}. Seeds per arm "
           f"to detect the observed difference |a - b| and a difference of {detect:g} at alpha "
           f"{ALPHA:g}/{m} = {alpha_m:.4g}, power {POWER:g}, two-sided, from the pooled per-seed SD: "
           f"Student-t corrected (normal approximation)."]
    rows = {}
    for k, _ in tested:
        rows[k] = []
        for a, b in pairs:
            xa, xb = value(a, k), value(b, k)
            diff, half, _, _ = welch(xa, xb)
            plo, phi = bootstrap_ci([xa, xb], prob_improvement, reps, _rng(seed, "p_improvement", k, a, b))
            sd = pooled_sd(xa, xb)
            rows[k].append({"a": a, "b": b, "xa": xa, "xb": xb, "diff": diff, "half": half, "p": welch_p(xa, xb),
                            "pi": prob_improvement(xa, xb), "plo": plo, "phi": phi, "sd": sd,
                            "n_obs": seeds_needed(sd, abs(diff), alpha_m), "n_det": seeds_needed(sd, detect, alpha_m)})
    families = [[r for k, _ in tested for r in rows[k]]] if family == "all" else [rows[k] for k, _ in tested]
    for fam in families:
        for r, padj in zip(fam, holm([r["p"] for r in fam])):
            r["padj"] = padj
    for k, title in tested:
        md += ["", f"**{title}**", "",
               "| a | b | seeds | a - b | P(a > b) | p | Holm p | verdict | seeds for observed | "
               f"seeds for d = {detect:g} | pooled SD |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in rows[k]:
            a, b, na, nb = r["a"], r["b"], len(r["xa"]), len(r["xb"])
            seeds = f"{na}" if na == nb else f"{na}/{nb}"
            verdict = _verdict(a, b, r["diff"], r["padj"], na, nb)
            md.append(f"| {a} | {b} | {seeds} | {r['diff']:+.2f} ± {r['half']:.2f} | {r['pi']:.2f} "
                      f"[{r['plo']:.2f}, {r['phi']:.2f}] | {r['p']:.3g} | {r['padj']:.3g} | {verdict} "
                      f"| {_fmt_seeds(r['n_obs'][0])} ({_fmt_seeds(r['n_obs'][1])}) "
                      f"| {_fmt_seeds(r['n_det'][0])} ({_fmt_seeds(r['n_det'][1])}) | {r['sd']:.2f} |")
    if ceiling is not None:
        # A count of runs, not a mean: a late dip of one episode takes a run off the ceiling, which
        # a mean over seeds near the ceiling hardly shows.
        at = {s: sum(v >= ceiling for v in value(s, "last20")) for s in available}
        md += ["", f"**Runs whose last 20% is at the ceiling {ceiling:g}** (every episode of the last fifth at "
               f"{ceiling:g}). p: two-sided Fisher exact test of the two counts; Holm p: adjusted over the "
               f"{len(pairs)} pairs; verdict at Holm p < {ALPHA:g}.", "",
               "| a | b | a at ceiling | b at ceiling | difference of fractions | p | Holm p | verdict |",
               "|---|---|---|---|---|---|---|---|"]
        ps = [fisher_exact(at[a], len(metrics[a]), at[b], len(metrics[b])) for a, b in pairs]
        for (a, b), p, padj in zip(pairs, ps, holm(ps)):
            na, nb = len(metrics[a]), len(metrics[b])
            d = at[a] / na - at[b] / nb
            verdict = _verdict(a, b, d, padj, na, nb)
            md.append(f"| {a} | {b} | {at[a]}/{na} | {at[b]}/{nb} | {d:+.2f} | {p:.3g} | {padj:.3g} | {verdict} |")
    files = {}
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["strategy", "seed", "episodes", "auc", "last20", "episodes_to_threshold", "censored",
                "ms_per_env_step"])
    for s in available:
        for (sd, _), mt in zip(runs[s], metrics[s]):
            censored = mt["reach"] is None
            w.writerow([s, sd, episodes, repr(mt["auc"]), repr(mt["last20"]),
                        episodes if censored else mt["reach"], int(censored),
                        "" if mt["ms_per_step"] is None else repr(mt["ms_per_step"])])
    files["per_run_metrics.csv"] = buf.getvalue()
    for k in TESTED:
        allv = [v for s in available for v in value(s, k)]
        lo, hi = min(allv), max(allv)
        # The grid starts just below the lowest run so that every profile starts at 1.
        lo -= 1e-9 * max(1.0, abs(lo))
        taus = [lo + (hi - lo) * i / (grid - 1) for i in range(grid)]
        cols = {s: profile(value(s, k), taus) for s in available}
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["tau"] + available)
        for i, tau in enumerate(taus):
            w.writerow([f"{tau:.6g}"] + [f"{cols[s][i]:.6g}" for s in available])
        files[f"performance_profile_{k}.csv"] = buf.getvalue()
    md += ["", "Performance profiles (fraction of runs with score > tau): performance_profile_auc.csv, "
           "performance_profile_last20.csv" + (", performance_profiles.png." if shutil.which("gnuplot") else
                                                "; no plot: gnuplot is not on PATH.")]
    text = "\n".join(md) + "\n"
    files["statistics.md"] = text
    return text, files, available


def _gp_quote(path):
    return "'" + path.replace("'", "''") + "'"


def plot_profiles(folder, strategies):
    """performance_profiles.png from the two profile CSVs in folder, written through a temporary
    file. Returns (failed, message): a missing gnuplot is a note, a failing one an error."""
    if not shutil.which("gnuplot"):
        return False, "performance_profiles.png skipped: gnuplot is not on PATH"
    target = os.path.join(folder, "performance_profiles.png")
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".performance_profiles.png.", suffix=".tmp")
    os.close(fd)
    _chmod_as_new_file(tmp)
    script = ['set terminal pngcairo size 1200,500 enhanced font "sans,11"', f"set output {_gp_quote(tmp)}",
              'set datafile separator ","', "set grid", "set key bottom left", "set yrange [0:1.05]",
              'set ylabel "fraction of runs with score > {/Symbol t}"', 'set xlabel "{/Symbol t} (mean return)"',
              "set multiplot layout 1,2"]
    styles = line_styles(strategies)
    for k, title in (("auc", "all episodes"), ("last20", f"last {LAST_FRACTION:.0%} of episodes")):
        data = os.path.join(folder, f"performance_profile_{k}.csv")
        with open(data, newline="") as fh:
            taus = [float(r[0]) for r in list(csv.reader(fh))[1:]]
        # A step at the largest tau (many runs at a return ceiling) would sit on the frame.
        script += [f"set offsets 0, {0.03 * (taus[-1] - taus[0]) or 1.0:g}, 0, 0",
                   f'set title "Performance profile: mean return, {title}"',
                   "plot " + ", ".join(f"{_gp_quote(data)} using 1:{i + 2} with steps lw 2 {styles[s]}"
                                       + f" title columnheader({i + 2})" for i, s in enumerate(strategies))]
    script = "\n".join(script + ["unset multiplot", "set output", ""])
    res = subprocess.run(["gnuplot"], input=script, text=True, capture_output=True)
    if res.returncode != 0 or not os.path.getsize(tmp):
        os.unlink(tmp)
        return True, f"performance_profiles.png not written: gnuplot failed: {res.stderr.strip()}"
    os.replace(tmp, target)
    return False, None


# --- --per-seed -------------------------------------------------------------------------------

def _g(v):
    return "-" if math.isnan(v) else f"{v:.4g}"


def per_seed_report(out, strategies, columns, ranges, split):
    """Per-seed means of columns over episode ranges, their across-seed summaries and
    correlations, and (split = (column, value)) episodes below value against the rest."""
    need = list(dict.fromkeys(columns + ([split[0]] if split else [])))
    data = {}
    for s in strategies:
        data[s] = load_runs(out, s, need)
        for sd, cols in data[s]:
            n = len(cols[need[0]])
            for lo, hi in ranges:
                if n < hi:
                    f = os.path.join(out, s, f"seed_{sd}", "episodes.csv")
                    die(f"'{f}' has {n} episodes; range {lo}:{hi} needs {hi}; expected ranges within 0:{n}")
    lines = []
    heads = " | ".join(f"{lo}..{hi - 1}" for lo, hi in ranges)
    rule = "|---" * (len(ranges) + 1) + "|"
    for s in strategies:
        means = {c: [[finite_mean(cols[c][lo:hi]) for lo, hi in ranges] for _, cols in data[s]] for c in columns}
        for c in columns:
            lines += [f"Per-seed mean of {c}, strategy {s}, by episode range (nan values skipped).", "",
                      f"| seed | {heads} |", rule]
            for (sd, _), row in zip(data[s], means[c]):
                lines.append(f"| {sd} | " + " | ".join(_g(v) for v in row) + " |")
            per_range = [[row[j] for row in means[c] if not math.isnan(row[j])] for j in range(len(ranges))]
            for name, fn in (("mean", statistics.mean), ("median", statistics.median), ("IQM", iqm)):
                lines.append(f"| {name} | " + " | ".join(_g(fn(v)) if v else "-" for v in per_range) + " |")
            # How concentrated the mean is: a few extreme seeds can carry it against the median.
            cells = []
            for v in per_range:
                top, total = sorted(v, reverse=True)[:math.ceil(len(v) / 4)], math.fsum(v)
                cells.append(f"{math.fsum(top) / total:.0%}" if v and total > 0 and min(v) >= 0 else "-")
            lines.append("| top quarter of seeds' share of the sum | " + " | ".join(cells) + " |")
            for name, factor in (("seeds above previous range", 1.0), ("seeds above 2x previous range", 2.0)):
                cells = ["-"]
                for j in range(1, len(ranges)):
                    both = [row for row in means[c] if not math.isnan(row[j]) and not math.isnan(row[j - 1])]
                    cells.append(f"{sum(row[j] > factor * row[j - 1] for row in both)}/{len(both)}")
                lines.append(f"| {name} | " + " | ".join(cells) + " |")
            lines.append("")
        if len(columns) > 1:
            lines += [f"Across-seed correlation of per-seed means, strategy {s}: Pearson r and Spearman rho "
                      "(two-sided p).", "", f"| columns | {heads} |", rule]
            for i, ci in enumerate(columns):
                for cj in columns[i + 1:]:
                    cells = []
                    for j in range(len(ranges)):
                        pts = [(ri[j], rj[j]) for ri, rj in zip(means[ci], means[cj])
                               if not math.isnan(ri[j]) and not math.isnan(rj[j])]
                        x, y = [p[0] for p in pts], [p[1] for p in pts]
                        r, p = pearson(x, y)
                        rho, prho = spearman(x, y)
                        cells.append("-" if math.isnan(r) else f"r {r:+.2f} (p {p:.2g}), rho {rho:+.2f} (p {prho:.2g})")
                    lines.append(f"| {ci} / {cj} | " + " | ".join(cells) + " |")
            lines.append("")
        if split:
            sc, sv = split
            others = [c for c in columns if c != sc] or [sc]
            for lo, hi in ranges:
                lines += [f"Episodes {lo}..{hi - 1} of strategy {s} split at {sc} < {sv:g}: episode counts and "
                          f"mean {', '.join(others)} (nan values skipped).", "",
                          "| seed | episodes < | " + " | ".join(f"{c} <" for c in others) + " | episodes >= | "
                          + " | ".join(f"{c} >=" for c in others) + " |", "|---" * (2 * len(others) + 3) + "|"]
                pooled = ({c: [] for c in others}, {c: [] for c in others})  # (below, at or above)
                within = {c: [] for c in others}  # per seed: mean below - mean at or above
                for sd, cols in data[s]:
                    # nan compares false both ways, so an episode without a value is in neither group.
                    groups = ([e for e in range(lo, hi) if cols[sc][e] < sv],
                              [e for e in range(lo, hi) if cols[sc][e] >= sv])
                    cells = []
                    for g, eps in enumerate(groups):
                        cells.append(str(len(eps)))
                        for c in others:
                            vals = [cols[c][e] for e in eps]
                            pooled[g][c] += vals
                            cells.append(_g(finite_mean(vals)))
                    for c in others:
                        mb, ma = (finite_mean([cols[c][e] for e in eps]) for eps in groups)
                        if not math.isnan(mb) and not math.isnan(ma):
                            within[c].append(mb - ma)
                    lines.append(f"| {sd} | " + " | ".join(cells) + " |")
                cells = []
                for g in pooled:
                    cells += [str(len(g[others[0]]))] + [_g(finite_mean(g[c])) for c in others]
                lines.append("| pooled | " + " | ".join(cells) + " |")
                lines.append("")
                for c in others:
                    d = within[c]
                    if d:
                        lines.append(f"Within-seed {c} (< minus >=), {len(d)} seeds with both: mean {_g(statistics.mean(d))}, "
                                     f"median {_g(statistics.median(d))}, positive in {sum(v > 0 for v in d)}.")
                lines.append("")
    return "\n".join(lines).rstrip() + "\n"


# --- self-test --------------------------------------------------------------------------------

def _close(got, expected, tol, what):
    assert abs(got - expected) <= tol, f"{what} = {got!r}, expected {expected!r} (tolerance {tol})"


def _write_runs(root, strategy, per_seed_returns, extra=None):
    for seed, returns in enumerate(per_seed_returns):
        os.makedirs(os.path.join(root, strategy, f"seed_{seed}"))
        with open(os.path.join(root, strategy, f"seed_{seed}", "episodes.csv"), "w") as fh:
            fh.write("episode,return" + ("," + ",".join(extra) if extra else "") + "\n")
            for e, r in enumerate(returns):
                more = "".join("," + str(extra[c](seed, e, r)) for c in extra) if extra else ""
                fh.write(f"{e},{r}{more}\n")


def _exit_status(argv):
    """(exit status, what main(argv) printed to stderr)."""
    saved, sys.stderr = sys.stderr, io.StringIO()
    try:
        main(argv)
        code = 0
    except SystemExit as e:
        code = e.code
    finally:
        err, sys.stderr = sys.stderr.getvalue(), saved
    return code, err


def self_test_statistics():
    # Normal quantiles to table precision, and symmetric in the tails.
    for p, z in ((0.975, 1.959964), (0.8, 0.841621), (0.5, 0.0), (0.995, 2.575829), (1e-9, -5.997807)):
        _close(normal_quantile(p), z, 1e-6, f"normal_quantile({p})")
    _close(normal_quantile(0.025), -normal_quantile(0.975), 1e-12, "normal_quantile symmetry")
    for p in (1e-12, 1e-4, 0.01, 0.02425, 0.1, 0.3, 0.6, 0.9, 0.99, 1 - 1e-6):
        lo, hi = -10.0, 10.0  # bisection on math.erfc: independent of Acklam's coefficients
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if normal_cdf(mid) < p else (lo, mid)
        _close(normal_quantile(p), lo, 1e-9 * max(1.0, abs(lo)), f"normal_quantile({p}) against bisection")
    # IQM: n divisible by 4 is the plain mean of the middle half; otherwise the boundary runs
    # count fractionally (n = 10: the middle half is [2.5, 7.5], so the 3rd and 8th values weigh 1/2).
    _close(iqm(range(1, 9)), 4.5, 1e-12, "iqm(1..8)")
    _close(iqm([i * i for i in range(1, 11)]), (0.5 * 9 + 16 + 25 + 36 + 49 + 0.5 * 64) / 5, 1e-12, "iqm(squares, n=10)")
    _close(iqm([16, 1, 8, 2, 4]), (0.75 * 2 + 4 + 0.75 * 8) / 2.5, 1e-12, "iqm(n=5)")
    _close(iqm([5.0]), 5.0, 0.0, "iqm(one value)")
    _close(iqm([1, 2, 3, 4, 5, 6, 7, math.inf]), 4.5, 1e-12, "iqm with inf outside the middle half")
    assert iqm([1, 2, 3, math.inf, math.inf, math.inf, 7, 8]) == math.inf
    # Percentiles as numpy's default.
    _close(percentile([1, 2, 3, 4], 0.5), 2.5, 1e-12, "percentile")
    _close(percentile([1, 2, 3, 4, 5], 0.975), 4.9, 1e-12, "percentile")
    assert percentile([1, math.inf, math.inf], 0.975) == math.inf and percentile([1, 2, math.inf], 0.5) == 2
    # Bootstrap: a constant sample has a point interval; the generator is seeded by name.
    assert bootstrap_ci([[3.0] * 7], iqm, 500, random.Random(1)) == (3.0, 3.0)
    assert bootstrap_ci([[1.0, 2.0, 9.0, 4.0]], iqm, 300, _rng(0, "x")) == \
        bootstrap_ci([[1.0, 2.0, 9.0, 4.0]], iqm, 300, _rng(0, "x"))
    lo, hi = bootstrap_ci([list(range(20))], iqm, 2000, random.Random(0))
    assert lo < iqm(range(20)) < hi and hi - lo < 10, (lo, hi)
    # Probability of improvement.
    assert prob_improvement([5, 6, 7], [1, 2]) == 1.0 and prob_improvement([1, 2], [5, 6, 7]) == 0.0
    assert prob_improvement([1, 2, 3], [1, 2, 3]) == 0.5 and prob_improvement([4, 4], [4]) == 0.5
    _close(prob_improvement([3, 4, 5], [1, 3]), 5.5 / 6, 1e-12, "P(X > Y) with a tie")
    assert bootstrap_ci([[5, 6, 7], [1, 2]], prob_improvement, 200, random.Random(0)) == (1.0, 1.0)
    # Holm on known p-values: sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1, made monotone.
    got = holm([0.01, 0.04, 0.03, 0.005])
    for g, e in zip(got, (0.03, 0.06, 0.06, 0.02)):
        _close(g, e, 1e-12, f"holm {got}")
    assert holm([0.5, 0.9]) == [1.0, 1.0] and holm([0.3]) == [0.3] and holm([0.04, 0.01]) == [0.04, 0.02]
    # Fisher exact, two-sided, against R's fisher.test: the tea-tasting table [[3, 1], [1, 3]]
    # gives 34/70; [[1, 9], [11, 3]] gives 0.002759; symmetric in the two arms; equal counts give 1.
    _close(fisher_exact(3, 4, 1, 4), 34 / 70, 1e-12, "fisher_exact tea tasting")
    _close(fisher_exact(1, 10, 11, 14), 0.002759456, 1e-8, "fisher_exact [[1, 9], [11, 3]]")
    _close(fisher_exact(11, 14, 1, 10), fisher_exact(1, 10, 11, 14), 1e-15, "fisher_exact symmetry")
    assert fisher_exact(5, 10, 5, 10) == 1.0 and fisher_exact(0, 5, 0, 5) == 1.0
    # Welch p: two samples of 20 with equal variances have 38 df, whose 0.975 quantile is 2.0244
    # (see self_test), so a shift of 2.0244 standard errors has p = 0.05.
    a = [0.0] * 10 + [1.0] * 10
    shift = 2.0244 * math.sqrt(2 * statistics.variance(a) / 20)
    _close(welch_p([v + shift for v in a], a), 0.05, 2e-4, "welch_p at t = 2.0244, df = 38")
    assert welch_p([1, 1, 1], [2, 2, 2]) == 0.0 and welch_p([1, 2, 3], [1, 2, 3]) == 1.0
    # Seeds per arm. sd = d, alpha 0.05, power 0.8: normal 2 (1.959964 + 0.841621)^2 = 15.698,
    # so 16; the t-corrected answer is the textbook 17. sd = 2 d: 4 x 15.698 = 62.79, so 63.
    assert seeds_needed(1.0, 1.0) == (17, 16), seeds_needed(1.0, 1.0)
    assert seeds_needed(2.0, 1.0)[1] == 63 and seeds_needed(3.0, 1.5)[1] == 63
    # alpha 0.05 / 7: z_{1 - 0.05/14} = 2.690110, so 2 (2.690110 + 0.841621)^2 = 24.95, 25.
    _close(normal_quantile(1 - 0.05 / 14), 2.690110, 1e-6, "z at alpha 0.05/7")
    assert seeds_needed(1.0, 1.0, 0.05 / 7)[1] == 25
    assert seeds_needed(1.0, 0.0) == (math.inf, math.inf) and seeds_needed(0.0, 1.0) == (2, 2)
    _close(pooled_sd([1, 2, 3], [2, 4, 6, 8]), math.sqrt((2 * 1 + 3 * (20 / 3)) / 5), 1e-12, "pooled_sd")
    # Per-run metrics: AUC, last fifth, trailing-window threshold (episode 5 is the first whose
    # 2-episode mean reaches 9: (8 + 10) / 2; 4 the first to reach 7), censored when never reached;
    # the window must be full, so a threshold of 0 with window 10 is reached at episode 9.
    r = [0, 2, 4, 6, 8, 10, 10, 10, 10, 10]
    assert run_metrics(r, 9, 2) == {"auc": 7, "last20": 10, "reach": 5}, run_metrics(r, 9, 2)
    assert run_metrics(r, 7, 2)["reach"] == 4 and run_metrics(r, 0, 10)["reach"] == 9
    assert run_metrics(r, 11, 3)["reach"] is None and last_start(200) == 160 and last_start(3) == 2
    # Profiles are strict: a score equal to tau does not count.
    assert profile([1, 2, 3, 4], [0, 2.5, 4]) == [1.0, 0.5, 0.0]
    # Correlations.
    _close(pearson([1, 2, 3, 4], [1, 3, 2, 4])[0], 0.8, 1e-12, "pearson")
    _close(pearson([1, 2, 3, 4], [1, 3, 2, 4])[1], 0.2, 1e-9, "pearson p (t = 0.8 sqrt(2/0.36), 2 df)")
    _close(spearman([1, 2, 3, 4], [10, 30, 20, 1000])[0], 0.8, 1e-12, "spearman")
    assert ranks([3, 1, 3, 2]) == [3.5, 1.0, 3.5, 2.0]
    assert math.isnan(pearson([1, 1, 1], [1, 2, 3])[0])


def self_test_modes():
    # Own colours solid; the others distinct, dashed, none of them an own colour.
    st = line_styles(["none", "mbpo", "adaptive", "macura", "m2ac"])
    assert st["none"] == "lc rgb '#000000'" and st["adaptive"] == "lc rgb '#d62728'", st
    extra = [st[s] for s in ("mbpo", "macura", "m2ac")]
    assert len(set(extra)) == 3 and all(e.endswith(" dt 2") for e in extra), st
    assert not any(c in e for c in COLORS.values() for e in extra), st
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "cmp")
        # Strategy x is better than y in every run; z is y shifted by less than its noise.
        noise = (-3, -1, 0, 1, 2, 5, -4, 0)
        _write_runs(out, "x", [[150 + n + e for e in range(20)] for n in noise])
        _write_runs(out, "y", [[100 + n + e for e in range(20)] for n in noise])
        _write_runs(out, "z", [[101 + n + e for e in range(20)] for n in reversed(noise)])
        text, files, strategies = build_report(out, [("x", "y"), ("z", "y")], 115, 3, 300, 0, 2.0)
        assert strategies == ["x", "y", "z"], strategies
        for name in ("fixed10", "adaptive", "none", "fixed2", "adaptive-unnorm"):
            _write_runs(os.path.join(d, "order"), name, [[1]])
        assert strategies_in(os.path.join(d, "order")) == ["none", "fixed2", "fixed10", "adaptive", "adaptive-unnorm"]
        # Labels with ':' of their own are cut where both sides are strategies of the folder.
        known = ["none", "random-stop:mean=2.5", "adaptive:c=0.5"]
        assert parse_pairs("adaptive:c=0.5:random-stop:mean=2.5,none:adaptive", known) == \
            [("adaptive:c=0.5", "random-stop:mean=2.5"), ("none", "adaptive")]
        # AUC of a run is level + noise + 9.5; IQM over the 8 noises (sorted -4..5, middle 4:
        # -1, 0, 0, 1) is 0, so IQMs are 159.5 and 109.5.
        assert "| x | 8 | 159.5 [" in text and "| y | 8 | 109.5 [" in text, text
        assert "| x | y | 8 | +50.00 ± " in text and "| 1.00 [1.00, 1.00] |" in text, text
        assert "| x > y |" in text and "| z | y | 8 | +1.00 ± " in text, text
        assert "not distinguishable at 8 seeds" in text, text
        assert "adjusted over the 2 pairs of the metric" in text and "0.05/2 = 0.025" in text, text
        text_all = build_report(out, [("x", "y"), ("z", "y")], 115, 3, 300, 0, 2.0, "all")[0]
        # --ceiling: 6 of 6 runs of p end at 200, 1 of 6 of q (one dip in the last fifth is enough
        # to leave it); Fisher [[6, 0], [1, 5]]: 2 C(6, 1) / C(12, 7) = 12/792 on either tail.
        ceil = os.path.join(d, "ceil")
        _write_runs(ceil, "p", [[100] * 15 + [200] * 5] * 6)
        _write_runs(ceil, "q", [[100] * 15 + [200] * 5] + [[100] * 15 + [200] * 4 + [199]] * 5)
        text_ceil = build_report(ceil, [("p", "q")], 150, 3, 100, 0, 2.0, ceiling=200)[0]
        assert f"| p | q | 6/6 | 1/6 | +0.83 | {12 / 792:.3g} | {12 / 792:.3g} | p > q |" in text_ceil, text_ceil
        assert "at the ceiling" not in text
        assert "adjusted over all 4 tests" in text_all and "0.05/4 = 0.0125" in text_all, text_all
        # z - y has the same p on both metrics (every run is a line, so its last fifth is its mean
        # plus a constant), and x - y's is far smaller: Holm leaves it at p over the 2 pairs of a
        # metric and makes it 2 p over all 4 tests.
        pz = welch_p([101 + n + 9.5 for n in noise], [100 + n + 9.5 for n in noise])
        assert f"| {pz:.3g} | {pz:.3g} | not distinguishable" in text, text
        assert f"| {pz:.3g} | {min(1.0, 2 * pz):.3g} | not distinguishable" in text_all, text_all
        # y reaches a trailing 3-episode mean of 115 at episode 16 - noise, so its noise -4 run,
        # which would need episode 20, is censored at the run length; all of x from episode 2.
        rows = list(csv.DictReader(io.StringIO(files["per_run_metrics.csv"])))
        assert [(r["episodes_to_threshold"], r["censored"]) for r in rows if r["strategy"] == "y"] == \
            [(str(min(16 - n, 20)), str(int(16 - n >= 20))) for n in noise], rows
        assert {r["episodes_to_threshold"] for r in rows if r["strategy"] == "x"} == {"2"}
        assert all(r["ms_per_env_step"] == "" for r in rows), rows  # no wall_seconds column: no cost
        assert "| 8/8 | 2.0 [2.0, 2.0] | 2.0 | - |" in text, text
        # Runs with wall_seconds and length: seed s's episodes take (s + 1) ms per step.
        costed = os.path.join(d, "costed")
        extra = {"length": lambda sd, e, r: 10, "wall_seconds": lambda sd, e, r: 0.01 * (sd + 1)}
        _write_runs(costed, "a", [[1, 2, 3]] * 3, extra)
        _write_runs(costed, "b", [[2, 3, 4]] * 3, extra)
        text_c, files_c, _ = build_report(costed, [("a", "b")], 3, 1, 100, 0, 1.0)
        assert "| 2.00 [1.00, 3.00] |" in text_c, text_c
        got = [float(r["ms_per_env_step"]) for r in csv.DictReader(io.StringIO(files_c["per_run_metrics.csv"]))]
        assert all(abs(g - e) < 1e-9 for g, e in zip(got, [1, 2, 3, 1, 2, 3])), got
        text2, files2, _ = build_report(out, [("x", "y")], 140, 3, 300, 0, 2.0)
        y = [r for r in csv.DictReader(io.StringIO(files2["per_run_metrics.csv"])) if r["strategy"] == "y"]
        assert all(r["censored"] == "1" and r["episodes_to_threshold"] == "20" for r in y), y
        assert "| y | 8 | 109.5 [" in text2 and "| 0/8 | censored [censored, censored] | censored |" in text2, text2
        prof = list(csv.reader(io.StringIO(files["performance_profile_auc.csv"])))
        assert prof[0] == ["tau", "x", "y", "z"] and prof[1][1:] == ["1", "1", "1"] and prof[-1][1:] == ["0", "0", "0"]
        # --write writes the files atomically (no temporaries left); bad inputs exit 2 first.
        dest = os.path.join(d, "dest")
        os.makedirs(dest)
        for argv, named in (([out, "--report", "--pairs", "x:nope", "--write", dest], "'nope'"),
                            ([out, "--report", "--pairs", "x:y,y", "--write", dest], "'y' is not a:b"),
                            ([out, "--report", "--pairs", "x:y", "--window", "0", "--write", dest], "--window 0"),
                            ([out, "--report", "--pairs", "x:y", "--window", "21", "--write", dest], "--window 21"),
                            ([out, "--report", "--bootstrap-reps", "10", "--write", dest], "--bootstrap-reps 10"),
                            ([out, "--report", "--pairs", "x:y", "--write", os.path.join(d, "nodir")], "nodir"),
                            ([os.path.join(d, "missing"), "--report"], "missing"),
                            ([out, "--per-seed", "x", "--ranges", "5:3"], "'5:3'"),
                            ([out, "--per-seed", "x", "--ranges", "0:30"], "0:30"),
                            ([out, "--per-seed", "x", "--ranges", "0:5", "--columns", "return,bogus"], "'bogus'"),
                            ([out, "--per-seed", "x", "--ranges", "0:5", "--split", "return"], "'return'"),
                            ([out, "--per-seed", "nope", "--ranges", "0:5"], "'nope'"),
                            ([out, "--pairs", "x:y", "--episodes", "3:1"], "'3:1'")):
            code, err = _exit_status(argv)
            assert code == EXIT_BAD_INPUT and named in err and "expected" in err, (argv, code, err)
            assert os.listdir(dest) == [], (argv, os.listdir(dest))
        saved = sys.stdout
        sys.stdout = io.StringIO()
        try:
            code, err = _exit_status([out, "--report", "--pairs", "x:y,z:y", "--threshold", "115", "--window",
                                      "3", "--bootstrap-reps", "300", "--detect", "2", "--write", dest])
        finally:
            printed, sys.stdout = sys.stdout.getvalue(), saved
        # A gnuplot without pngcairo fails the plot (exit 1) but not the statistics checked here.
        assert code == 0 or (code == 1 and "gnuplot failed" in err), (code, err)
        names = set(os.listdir(dest))
        assert {"statistics.md", "per_run_metrics.csv", "performance_profile_auc.csv",
                "performance_profile_last20.csv"} <= names and not any(n.endswith(".tmp") for n in names), names
        assert ("performance_profiles.png" in names) == (code == 0 and shutil.which("gnuplot") is not None), names
        with open(os.path.join(dest, "statistics.md")) as fh:
            assert fh.read() == text and text in printed
        # --per-seed: per-seed means by range, counts of rising seeds, split and correlation.
        extra = {"h": lambda s, e, r: (s + 1) * (1 if e < 4 else 3), "v": lambda s, e, r: "nan" if e == 0 else e}
        _write_runs(out, "w", [[10, 20, 200, 200, 150, 200, 200, 200]] * 2 + [[10, 20, 30, 40, 50, 60, 70, 200]],
                    extra)
        got = per_seed_report(out, ["w"], ["return", "h", "v"], [(0, 4), (4, 8)], ("return", 200.0))
        for row in ("| 0 | 107.5 | 187.5 |", "| 2 | 25 | 95 |", "| median | 107.5 | 187.5 |",
                    "| seeds above previous range | - | 3/3 |", "| seeds above 2x previous range | - | 1/3 |",
                    "| 0 | 1 | 3 |", "| 2 | 3 | 9 |", "| 0 | 2 | 5.5 |", "| IQM | 93.75 | 172.1 |",
                    # return means (107.5, 107.5, 25) against h (1, 2, 3): r = -82.5 / sqrt(9075);
                    # with 1 df, P(|T| > sqrt(3)) = 1/3; v is the same for every seed: undefined.
                    "| return / h | r -0.87 (p 0.33), rho -0.87 (p 0.33) |", "| return / v | - | - |",
                    # The top quarter (ceil(3/4) = 1 seed) of (25, 107.5, 107.5) holds 107.5 / 240.
                    "| top quarter of seeds' share of the sum | 45% | 40% |",
                    # Pooled over seeds, the episodes below 200 have the longer h (2.25 against 1.5)
                    # although within every seed h does not differ: the split reports both.
                    "| 2 | 4 | 3 | 2 | 0 | - | - |", "| pooled | 8 | 2.25 | 1.6 | 4 | 1.5 | 2.5 |",
                    "Within-seed h (< minus >=), 2 seeds with both: mean 0, median 0, positive in 0."):
            assert row in got, f"expected {row!r} in:\n{got}"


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
    self_test_statistics()
    self_test_modes()
    print("strategy_differences self-test: ok")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", help="a finished comparison's output folder")
    ap.add_argument("--pairs", default="none:adaptive,none:fixed1,fixed5:fixed1,fixed10:fixed1,"
                    "adaptive-unnorm:adaptive,none:adaptive-unnorm,none:fixed5",
                    help="comma-separated a:b pairs of strategy labels (a label may hold ':': the pair is cut where both sides are strategies of the folder)")
    ap.add_argument("--episodes", default="0:200", help="episode range lo:hi (hi exclusive)")
    ap.add_argument("--ranges", help="comma-separated lo:hi episode ranges: summarize aggregate.csv instead "
                    "(with --per-seed: the ranges of the per-seed summaries)")
    ap.add_argument("--reach", type=float, default=190.0, help="return level for --ranges' first-episode line")
    ap.add_argument("--report", action="store_true", help="per-run metrics, IQMs, P(improvement), Holm tests, "
                    "seeds needed and performance profiles")
    ap.add_argument("--threshold", type=float, default=195.0, help="--report: return level of episodes to threshold")
    ap.add_argument("--window", type=int, default=10, help="--report: trailing episodes averaged for the threshold")
    ap.add_argument("--bootstrap-reps", type=int, default=2000, help="--report: bootstrap resamples")
    ap.add_argument("--seed", type=int, default=0, help="--report: seed of the bootstrap generators")
    ap.add_argument("--detect", type=float, default=2.0, help="--report: difference (return units) for the "
                    "seeds-needed column")
    ap.add_argument("--holm-family", choices=("metric", "all"), default="metric",
                    help="--report: Holm over the pairs of each metric, or over every pair and metric at once")
    ap.add_argument("--ceiling", type=float, help="--report: also count per strategy the runs whose last 20%% "
                    "is at this return (e.g. 200) and test the counts per pair (Fisher exact, Holm)")
    ap.add_argument("--write", metavar="DIR", help="--report: also write its files into this existing folder")
    ap.add_argument("--per-seed", metavar="STRATEGIES", help="comma-separated strategies: per-seed summaries "
                    "over --ranges")
    ap.add_argument("--columns", default="return", help="--per-seed: comma-separated episodes.csv columns")
    ap.add_argument("--split", metavar="COL:V", help="--per-seed: compare episodes with COL < V against COL >= V")
    ap.add_argument("--self-test", action="store_true", help="check the statistics on known cases and exit")
    args = ap.parse_args(argv)
    try:
        if args.self_test:
            self_test()
            return
        if not args.out or not os.path.isdir(args.out):
            die(f"'{args.out}' is not a folder; expected a comparison's output folder")
        if args.ceiling is not None and not args.report:
            die(f"--ceiling {args.ceiling:g} counts runs of --report; expected it together with --report")
        if args.per_seed:
            if not args.ranges:
                die("--per-seed needs --ranges; expected e.g. --ranges 20:50,100:200")
            ranges = [parse_range(r) for r in args.ranges.split(",")]
            columns = [c for c in args.columns.split(",") if c]
            if not columns:
                die(f"--columns '{args.columns}' names no column; expected e.g. return,mean_horizon")
            split = None
            if args.split:
                col, _, val = args.split.rpartition(":")
                try:
                    split = (col, float(val))
                except ValueError:
                    split = None
                if not col or split is None:
                    die(f"--split '{args.split}' is not COL:V; expected e.g. return:200")
            print(per_seed_report(args.out, [s for s in args.per_seed.split(",") if s], columns, ranges, split),
                  end="")
            return
        if args.ranges:
            print(ranges_report(args.out, [parse_range(r) for r in args.ranges.split(",")], args.reach))
            return
        pairs = parse_pairs(args.pairs, strategies_in(args.out))
        if args.report:
            if args.window < 1:
                die(f"--window {args.window} is not a positive episode count; expected >= 1")
            if args.bootstrap_reps < 100:
                die(f"--bootstrap-reps {args.bootstrap_reps} is too few for a 95% percentile interval; expected >= 100")
            if not args.detect > 0:
                die(f"--detect {args.detect} is not a positive difference; expected e.g. 2")
            if args.ceiling is not None and not math.isfinite(args.ceiling):
                die(f"--ceiling {args.ceiling} is not a finite return; expected e.g. 200")
            if args.write and not os.path.isdir(args.write):
                die(f"--write '{args.write}' is not a folder; expected an existing folder for the report's files")
            text, files, strategies = build_report(args.out, pairs, args.threshold, args.window,
                                                   args.bootstrap_reps, args.seed, args.detect, args.holm_family,
                                                   ceiling=args.ceiling)
            print(text, end="")
            if args.write:
                for name, content in files.items():
                    write_atomic(os.path.join(args.write, name), content)
                failed, note = plot_profiles(args.write, strategies)
                if note:
                    print(f"strategy_differences: {note}", file=sys.stderr)
                if failed:
                    sys.exit(1)
            return
        lo, hi = parse_range(args.episodes)
        print(report(args.out, pairs, lo, hi))
    except BadInput as e:
        print(f"strategy_differences: {e}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


if __name__ == "__main__":
    main()
