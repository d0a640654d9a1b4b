#!/usr/bin/env python3
"""Which of our functions pay for the time spent in libraries whose symbols are stripped.

Debian's libtorch has no symbols, so a flat profile says "libtorch_cpu 20%" and a call-graph
report stops at its frames. This reads `perf script -F ip,sym,dso` output of a profile recorded
with `--call-graph dwarf` and charges every sample whose innermost frame is in one of the
library DSOs to the first frame above it that belongs to our binary and names an `ar::` function.

  perf record -F 299 --call-graph dwarf,16384 -o prof.data build/experiments/bench_vlearning \\
      --strategy fixed --horizon 20 --env CartPole-v0 --steps 2000
  perf script -i prof.data -F ip,sym,dso > prof.txt
  python3 experiments/perf_callers.py prof.txt --binary bench_vlearning [--top 25]

Prints the share of all samples that the libraries take, then per caller its share of all
samples. Samples with no `ar::` frame above the library frames count as "(none of ours)".
With `--callees-of ar::Rollout::run`, the samples charged to that caller are broken down by the
library function it called (the frame just below it).
"""
import argparse
import collections
import os
import re
import sys

LIBRARIES = ("libtorch_cpu", "libc.so", "libc10")


def die(msg):
    print(f"perf_callers: {msg}", file=sys.stderr)
    sys.exit(2)


def charge(text, binary, libraries=LIBRARIES, callees_of=None):
    """(samples, library samples, Counter of caller -> library samples) of `perf script` text.
    With `callees_of`, the Counter is of the library functions that caller called instead."""
    total, in_libs, callers = 0, 0, collections.Counter()
    for block in text.split("\n\n"):
        frames = [line.strip() for line in block.strip().split("\n") if line.strip()]
        if not frames:
            continue
        total += 1
        if not any(lib in frames[0] for lib in libraries):
            continue
        in_libs += 1
        who = "(none of ours)"
        for i in range(1, len(frames)):
            if binary in frames[i]:
                m = re.search(r"(ar::[\w:<>~]+)", frames[i])
                if m:
                    who = m.group(1)
                    if callees_of is not None:
                        # "<ip> <symbol> (<dso>)": the symbol and its library's file name
                        who = re.sub(r"^[0-9a-fA-F]+ ", "", frames[i - 1]) if who == callees_of else None
                    break
        if callees_of is not None and (who is None or who == "(none of ours)"):
            continue
        callers[who] += 1
    return total, in_libs, callers


def self_test():
    text = ("1 at::empty (libtorch_cpu.so)\n2 ar::Rollout::run (/b/bench_x)\n\n"
            "3 ar::kernel (/b/bench_x)\n\n"
            "4 malloc (libc.so.6)\n5 0x1 (libtorch_cpu.so)\n6 ar::Mlp::run (/b/bench_x)\n\n"
            "7 free (libc.so.6)\n8 main (/b/bench_x)\n")
    total, libs, c = charge(text, "bench_x")
    assert (total, libs) == (4, 3), (total, libs)
    assert c == {"ar::Rollout::run": 1, "ar::Mlp::run": 1, "(none of ours)": 1}, c
    _, _, c = charge(text, "bench_x", callees_of="ar::Mlp::run")
    assert c == {"0x1 (libtorch_cpu.so)": 1}, c
    print("perf_callers: self-test: ok")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("script", nargs="?", help="output of `perf script -F ip,sym,dso` (a --call-graph dwarf profile)")
    ap.add_argument("--binary", default="bench_vlearning", help="file name of our binary in the DSO column")
    ap.add_argument("--top", type=int, default=25, help="callers to print")
    ap.add_argument("--callees-of", metavar="FUNC", help="break FUNC's share down by the library function it called")
    ap.add_argument("--self-test", action="store_true", help="check the charging on a known case and exit")
    a = ap.parse_args()
    if a.self_test:
        self_test()
        return
    if a.script is None:
        die("expected the perf script output file (or --self-test)")
    if not os.path.isfile(a.script):
        die(f"'{a.script}' is not a file; expected the output of `perf script -F ip,sym,dso`")
    if a.top < 1:
        die(f"--top {a.top} is invalid; expected a positive count")
    with open(a.script, errors="replace") as fh:
        total, in_libs, callers = charge(fh.read(), a.binary, callees_of=a.callees_of)
    if total == 0:
        die(f"'{a.script}' holds no samples; expected `perf script` output")
    if a.callees_of is not None and not callers:
        die(f"no library samples are charged to '{a.callees_of}'; expected a caller the plain report lists")
    print(f"{total} samples; {in_libs} ({100.0 * in_libs / total:.1f}%) in {', '.join(LIBRARIES)}")
    head = f"library function called by {a.callees_of}" if a.callees_of else "caller (first ar:: frame above the library)"
    print(f"| {head} | share of all samples |")
    print("|---|---|")
    for who, n in callers.most_common(a.top):
        print(f"| {who} | {100.0 * n / total:.1f}% |")


if __name__ == "__main__":
    main()
