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
alpha / m: pass that as --alpha. Bad input exits 2 naming the value. Plain Python 3.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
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


def rate(text, name):
    r = float(text)
    if not 0.0 <= r <= 1.0:
        raise ValueError(f"{name} {text} is not a rate in [0, 1]")
    return r


def main(argv):
    try:
        opts = {"--alpha": 0.05, "--power": 0.8}
        below, pos, i = False, [], 0
        while i < len(argv):
            if argv[i] in opts:
                if i + 1 >= len(argv):
                    raise ValueError(f"{argv[i]} needs a value")
                opts[argv[i]] = float(argv[i + 1])
                i += 2
            elif argv[i] == "--below":
                below, i = True, i + 1
            elif argv[i].startswith("--"):
                raise ValueError(f"option '{argv[i]}' is unknown")
            else:
                pos.append(argv[i])
                i += 1
        alpha, target = opts["--alpha"], opts["--power"]
        if not 0.0 < alpha < 1.0:
            raise ValueError(f"--alpha {alpha} is not in (0, 1)")
        if not 0.0 < target < 1.0:
            raise ValueError(f"--power {target} is not in (0, 1)")
        if not pos:
            raise ValueError("no command given")
        cmd = pos[0]
        if cmd == "known" and len(pos) == 4:
            k, m = (int(v) for v in pos[1].split("/"))
            n = int(pos[2])
            if not (0 <= k <= m and m >= 1 and n >= 1):
                raise ValueError(f"K/M {pos[1]} and N {pos[2]} must be counts with 0 <= K <= M, M >= 1, N >= 1")
            rates = [rate(r, "RATE") for r in pos[3].split(",")]
            for r in rates:
                print(f"rate {r:g}: power {power_known(k, m, n, r, alpha, below):.2f}")
        elif cmd == "two" and len(pos) == 4:
            p0, p1, n = rate(pos[1], "P0"), rate(pos[2], "P1"), int(pos[3])
            if n < 1:
                raise ValueError(f"N {n} must be >= 1")
            print(f"power {power_two(p0, p1, n, alpha):.2f}")
        elif cmd == "seeds" and len(pos) == 3:
            p0, p1 = rate(pos[1], "P0"), rate(pos[2], "P1")
            if p1 <= p0:
                raise ValueError(f"P1 {p1:g} must exceed P0 {p0:g}")
            n = seeds(p0, p1, alpha, target)
            print(f"{n if n else 'more than 500'} runs per arm")
        else:
            raise ValueError(f"'{' '.join(pos)}' is not a command with its arguments")
    except ValueError as e:
        print(f"ceiling_power: {e}; expected known K/M N RATES | two P0 P1 N | seeds P0 P1 (see --help in the docstring)",
              file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main(sys.argv[1:])
