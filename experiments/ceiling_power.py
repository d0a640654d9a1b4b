#!/usr/bin/env python3
"""Exact power of the two-sided Fisher exact test that strategy_differences.py --ceiling runs on
counts of runs at the ceiling, and the runs per arm a difference of rates would need.
  python3 experiments/ceiling_power.py known K/M N RATE[,RATE...] [--alpha A] [--below]
      power that a new arm of N runs, each at the ceiling with probability RATE, gives p < A
      (default 0.05) against a known count K of M, with the new arm above it (--below: under it)
  python3 experiments/ceiling_power.py two P0 P1 N [--alpha A]
      power that arm b (rate P1) comes out above arm a (rate P0), N runs each, both binomial
  python3 experiments/ceiling_power.py seeds P0 P1 [--alpha A] [--power W]
      the smallest N per arm (2..500) at which `two` reaches power W (default 0.8). Exact powers
      of a discrete test are not monotone in N: the N printed is the first that reaches W.
The test is strategy_differences.fisher_exact (R's fisher.test). Holm's first step over m pairs is
alpha / m: pass that as --alpha. Options go before or after the command. Bad input exits 2
naming the value. Plain Python 3.
"""
import argparse
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cli_types  # noqa: E402
from strategy_differences import fisher_exact  # noqa: E402


def binom(n, k, p):
    return math.comb(n, k) * p ** k * (1.0 - p) ** (n - k)


def power_known(k_ref, m_ref, n, rate, alpha, below=False):
    """P(X gives Fisher p < alpha against k_ref / m_ref in the stated direction), X ~ Bin(n, rate)."""
    total = 0.0
    for x in range(n + 1):
        above = x / n > k_ref / m_ref
        if (above != below) and x / n != k_ref / m_ref and fisher_exact(x, n, k_ref, m_ref) < alpha:
            total += binom(n, x, rate)
    return total


def power_two(p0, p1, n, alpha):
    """P(B > A with Fisher p < alpha), A ~ Bin(n, p0), B ~ Bin(n, p1)."""
    total = 0.0
    for a in range(n + 1):
        pa = binom(n, a, p0)
        # For b above a the p-value falls as b grows: find the first b that passes.
        for b in range(a + 1, n + 1):
            if fisher_exact(b, n, a, n) < alpha:
                total += pa * sum(binom(n, y, p1) for y in range(b, n + 1))
                break
    return total


def seeds(p0, p1, alpha, power):
    for n in range(2, 501):
        if power_two(p0, p1, n, alpha) >= power:
            return n
    return None


def rates(text):
    return [rate(r) for r in text.split(",")]


known_count = cli_types.int_pair("/", lambda k, m: 0 <= k <= m and m >= 1, "K/M with 0 <= K <= M, M >= 1")
rate = cli_types.real(0, 1, closed=True)
unit = cli_types.real(0, 1)


def main(argv=None):
    ap = cli_types.parser("ceiling_power", __doc__)
    sub = ap.add_subparsers(dest="command", metavar="known|two|seeds", required=True)
    known = sub.add_parser("known", help="power against a known count", allow_abbrev=False)
    known.add_argument("ref", metavar="K/M", type=known_count)
    known.add_argument("n", metavar="N", type=cli_types.count(1))
    known.add_argument("rates", metavar="RATE[,RATE...]", type=rates)
    two = sub.add_parser("two", help="power of arm b above arm a", allow_abbrev=False)
    two.add_argument("p0", metavar="P0", type=rate)
    two.add_argument("p1", metavar="P1", type=rate)
    two.add_argument("n", metavar="N", type=cli_types.count(1))
    need = sub.add_parser("seeds", help="runs per arm for a power", allow_abbrev=False)
    need.add_argument("p0", metavar="P0", type=rate)
    need.add_argument("p1", metavar="P1", type=rate)
    # The options go before or after the command: each is defined on both parsers, the
    # subcommand's without a default so that it does not overwrite a value given before it.
    for p, suppress in ((ap, False), (known, True), (two, True), (need, True)):
        default = (lambda v: argparse.SUPPRESS if suppress else v)
        p.add_argument("--alpha", type=unit, default=default(0.05), action=cli_types.Once,
                       help="level of the test (Holm's first step: alpha / m)")
        p.add_argument("--power", type=unit, default=default(None), action=cli_types.Once,
                       help="seeds: target power (default 0.8)")
        p.add_argument("--below", nargs=0, default=default(False), action=cli_types.Once,
                       help="known: the new arm under the known count")
    args = ap.parse_args(argv)
    cli_types.once_across_commands(ap, args)
    if args.below and args.command != "known":
        ap.error(f"--below is an option of known; expected it with known, not {args.command}")
    if args.power is not None and args.command != "seeds":
        ap.error(f"--power is an option of seeds; expected it with seeds, not {args.command}")
    if args.command == "known":
        k, m = args.ref
        for r in args.rates:
            print(f"rate {r:g}: power {power_known(k, m, args.n, r, args.alpha, args.below):.2f}")
    elif args.command == "two":
        print(f"power {power_two(args.p0, args.p1, args.n, args.alpha):.2f}")
    else:
        if args.p1 <= args.p0:
            need.error(f"P1 {args.p1:g} must exceed P0 {args.p0:g}")
        n = seeds(args.p0, args.p1, args.alpha, 0.8 if args.power is None else args.power)
        print(f"{n if n else 'more than 500'} runs per arm")


if __name__ == "__main__":
    main()
