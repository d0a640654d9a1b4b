#!/usr/bin/env python3
"""Side-by-side speed of bench_vlearning and the PyTorch peer (shared/peers/vlearn_peer.py).

Runs both on the same workload (V-learning, CartPole-v1, the peer's hyperparameters, one
thread, the same number of environment steps from seed 0), interleaved so that both see the
same machine load, repeats each pair R times and prints medians as a markdown table. Then runs
two bench_vlearning processes at once to measure the throughput of both cores against one.
Peak RSS is each child's own (os.wait4). Standard library only.

  python3 experiments/perf_compare.py --bench build/experiments/bench_vlearning \
      --peer ../shared/peers/vlearn_peer.py --repeats 3 --steps 1500
  python3 experiments/perf_compare.py ... --smoke      # one short pass, for CI (no timing claims)
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

STRATEGIES = [("none", ["--strategy", "none"]),
              ("fixed5", ["--strategy", "fixed", "--horizon", "5"]),
              ("adaptive", ["--strategy", "adaptive"])]


def run_with_rss(cmd, env):
    """Runs cmd; returns its last JSON line and its peak RSS in MB as the kernel saw it (os.wait4)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    # The outputs are a few lines: reading one pipe to its end cannot block on the other.
    out, err = proc.stdout.read(), proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        sys.exit(f"perf_compare: {' '.join(cmd)} failed with exit code {code}:\n{err}")
    lines = [l for l in out.splitlines() if l.startswith("{")]
    if not lines:
        sys.exit(f"perf_compare: {' '.join(cmd)} printed no JSON line; expected one:\n{out}\n{err}")
    return json.loads(lines[-1]), usage.ru_maxrss / 1024.0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench", required=True, help="path of bench_vlearning")
    ap.add_argument("--peer", default="", help="path of vlearn_peer.py (empty: skip the peer)")
    ap.add_argument("--python", default="/usr/bin/python3", help="interpreter with Debian's python3-torch")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--strategies", default="none,fixed5,adaptive")
    ap.add_argument("--smoke", action="store_true", help="40 steps, 1 repeat: checks that everything runs")
    ap.add_argument("--out", default="", help="also write the raw figures here as JSON")
    args = ap.parse_args()
    if args.smoke:
        args.steps, args.repeats = 40, 1
    for path in [args.bench] + ([args.peer] if args.peer else []):
        if not os.path.exists(path):
            sys.exit(f"perf_compare: '{path}' does not exist; expected the path of the program to run")
    if args.repeats < 1 or args.steps < 1:
        sys.exit(f"perf_compare: --repeats {args.repeats} / --steps {args.steps} are invalid; expected >= 1")
    wanted = args.strategies.split(",")
    unknown = [w for w in wanted if w not in dict(STRATEGIES)]
    if unknown:
        sys.exit(f"perf_compare: strategies {unknown} are invalid; expected some of {[s for s, _ in STRATEGIES]}")

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    raw = {"steps": args.steps, "repeats": args.repeats, "ours": {}, "peer": {}, "parallel": {}}
    started = time.time()
    for label, flags in STRATEGIES:
        if label not in wanted:
            continue
        raw["ours"][label], raw["peer"][label] = [], []
        for _ in range(args.repeats):
            ours, rss = run_with_rss([args.bench, *flags, "--steps", str(args.steps), "--seed", "0"], env)
            ours["rss_mb"] = rss
            raw["ours"][label].append(ours)
            if args.peer:
                peer, rss = run_with_rss([args.python, args.peer, *flags, "--max-steps", str(args.steps),
                                          "--episodes", "100000", "--seed", "0", "--log-every", "0"], env)
                peer["rss_mb"] = rss
                raw["peer"][label].append(peer)

    # Two runs at once against one alone, interleaved (single, pair, single, pair, ...) so that
    # both see the same drift of the shared machine's load. Both of the pair run seed 0, the
    # same work as the single run (another seed's rollouts stop at other times and would not
    # compare like for like).
    par_label = "fixed5" if "fixed5" in wanted else wanted[0]
    flags = dict(STRATEGIES)[par_label]
    single, pair_totals = [], []
    for _ in range(args.repeats):
        single.append(run_with_rss([args.bench, *flags, "--steps", str(args.steps), "--seed", "0"], env)[0]["steps_per_s"])
        procs = [subprocess.Popen([args.bench, *flags, "--steps", str(args.steps), "--seed", "0"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True) for _ in range(2)]
        outs = [p.communicate()[0] for p in procs]
        if any(p.returncode != 0 for p in procs):
            sys.exit("perf_compare: a parallel bench_vlearning run failed")
        pair_totals.append(sum(json.loads([l for l in o.splitlines() if l.startswith("{")][-1])["steps_per_s"]
                               for o in outs))
    raw["parallel"] = {"strategy": par_label, "single_steps_per_s": single, "pair_total_steps_per_s": pair_totals}

    med = lambda xs: statistics.median(xs)
    print(f"Median of {args.repeats} interleaved runs, {args.steps} env steps each, seed 0, one thread, "
          f"CartPole-v1 ({time.time() - started:.0f} s in all).\n")
    print("| strategy | ours steps/s | peer steps/s | ratio | ours MFLOP/step | peer MFLOP/step | ours GFLOP/s | "
          "ours RSS MB | peer RSS MB | ours mean horizon | peer mean horizon |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for label, _ in STRATEGIES:
        if label not in wanted:
            continue
        o = raw["ours"][label]
        p = raw["peer"].get(label, [])
        o_sps = med([r["steps_per_s"] for r in o])
        p_sps = med([r["steps_per_s"] for r in p]) if p else float("nan")
        print(f"| {label} | {o_sps:.1f} | {p_sps:.1f} | {o_sps / p_sps:.2f}x | "
              f"{med([r['mflop_per_step'] for r in o]):.1f} | "
              f"{(med([r['mflop_per_step'] for r in p]) if p else float('nan')):.1f} | "
              f"{med([r['achieved_gflops'] for r in o]):.1f} | {max(r['rss_mb'] for r in o):.0f} | "
              f"{(max(r['rss_mb'] for r in p) if p else float('nan')):.0f} | "
              f"{med([r['mean_horizon'] for r in o]):.3f} | "
              f"{(med([r['mean_rollout_len'] for r in p]) if p else float('nan')):.3f} |")
    print(f"\nTwo {par_label} runs at once: {med(pair_totals):.1f} steps/s in total against {med(single):.1f} for one "
          f"alone ({med(pair_totals) / med(single):.2f}x).")
    if args.out:
        tmp = args.out + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(raw, fh, indent=1)
        os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
