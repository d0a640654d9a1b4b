#!/usr/bin/env python3
"""Kill and resume against the built mains (issue 13, LoopFlags --checkpoint-every): a sweep
SIGKILLed several times, each at a random moment after the killed process wrote a checkpoint,
and restarted each time ends with per-run
episodes.csv (all columns but the wall-clock ones) and evaluations.csv identical to an
uninterrupted sweep, at least two restarted processes logged that they resumed from a
checkpoint (so one resumed, went on, checkpointed and was killed again; else the test proves
nothing and fails), no checkpoint.pt or temporary file is left behind, and a bad
--checkpoint-every exits 2 with nothing written. Standard library only.

  checkpoints.py --paper-cartpole build/experiments/paper_cartpole \
                 --compare-agents build/experiments/compare_agents --compare-runs experiments/compare_runs.py
"""
import argparse
import csv
import glob
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

FAILURES = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        FAILURES.append(what)


def run(cmd):
    return subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def same_evaluations(a, b):
    fa = sorted(glob.glob(os.path.join(a, "*/seed_*/evaluations.csv")))
    ok = bool(fa)
    for f in fa:
        g = os.path.join(b, os.path.relpath(f, a))
        ok = ok and os.path.exists(g) and list(csv.reader(open(f))) == list(csv.reader(open(g)))
    return ok


def newest_checkpoint(out):
    times = [os.path.getmtime(f) for f in glob.glob(os.path.join(out, "*/seed_*/checkpoint.pt"))]
    return max(times) if times else 0.0


def kill_and_resume(name, cmd, out, rng, kills, logs):
    """Starts `cmd + --out out` and SIGKILLs it `kills` times, each time a random moment after
    that process wrote a checkpoint of its own, then runs it to the end. Returns how many of
    the processes logged that they resumed a run from its checkpoint."""
    texts = []
    for k in range(kills):
        start = time.time()
        log = os.path.join(logs, f"{name.replace(' ', '_')}_{k}.log")
        with open(log, "w") as f:
            p = subprocess.Popen(cmd + ["--out", out], stdout=f, stderr=subprocess.STDOUT)
            while p.poll() is None and newest_checkpoint(out) < start and time.time() - start < 120:
                time.sleep(0.02)
            # Short enough that two kills land before the sweep ends on a fast machine.
            time.sleep(rng.uniform(0.0, 0.5))
            done = p.poll() is not None
            if not done:
                p.send_signal(signal.SIGKILL)
            p.wait()
        texts.append(open(log).read())
        if done:
            break
        print(f"     {name}: killed after {time.time() - start:.1f} s (kill {k + 1})")
    r = run(cmd + ["--out", out])
    texts.append(r.stdout)
    check(r.returncode == 0, f"{name}: the restarted sweep completes (exit {r.returncode})" +
          ("" if r.returncode == 0 else "\n" + r.stdout[-2000:]))
    return sum(1 for t in texts if "resuming from checkpoint" in t)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--paper-cartpole", required=True)
    ap.add_argument("--compare-agents", required=True)
    ap.add_argument("--compare-runs", required=True)
    ap.add_argument("--kills", type=int, default=4)
    a = ap.parse_args()
    rng = random.Random(13)
    tmp = tempfile.mkdtemp(prefix="ar_checkpoints_")
    try:
        sweeps = {
            "paper_cartpole": [a.paper_cartpole, "--strategies", "adaptive,fixed2", "--seeds", "1", "--episodes", "30",
                               "--eval-every", "5", "--eval-episodes", "2", "--no-plots", "--jobs", "2"],
            "compare_agents dynaq": [a.compare_agents, "--agent", "dynaq", "--env", "CartPole-v1", "--strategies",
                                     "fixed2", "--seeds", "2", "--episodes", "60", "--eval-every", "5",
                                     "--eval-episodes", "1", "--no-plots", "--jobs", "2"],
        }
        for name, cmd in sweeps.items():
            tag = name.replace(" ", "_")
            whole, cut = os.path.join(tmp, tag + "_whole"), os.path.join(tmp, tag + "_killed")
            r = run(cmd + ["--out", whole])
            check(r.returncode == 0, f"{name}: the uninterrupted sweep completes")
            resumed = kill_and_resume(name, cmd + ["--checkpoint-every", "1"], cut, rng, a.kills, tmp)
            check(resumed >= 2, f"{name}: {resumed} restarted process(es) resumed from a checkpoint (at least 2 needed: "
                               "one that was killed after checkpointing again)")
            r = run([sys.executable, a.compare_runs, whole, cut])
            check(r.returncode == 0, f"{name}: killed-and-resumed episodes.csv equal the uninterrupted ones\n{r.stdout}")
            check(same_evaluations(whole, cut), f"{name}: evaluations.csv equal the uninterrupted ones")
            left = [os.path.relpath(f, cut) for f in glob.glob(os.path.join(cut, "**/*"), recursive=True)
                    if f.endswith("checkpoint.pt") or ".tmp." in os.path.basename(f)]
            check(not left, f"{name}: no checkpoint or temporary file is left ({left})")

        bad = os.path.join(tmp, "bad")
        r = run([a.paper_cartpole, "--checkpoint-every", "-1", "--seeds", "1", "--episodes", "2", "--no-plots", "--out", bad])
        check(r.returncode == 2 and "checkpoint-every" in r.stdout and not os.path.exists(bad),
              f"--checkpoint-every -1 exits 2 naming the flag, nothing written (exit {r.returncode})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{len(FAILURES)} failure(s)")
    sys.exit(1 if FAILURES else 0)


if __name__ == "__main__":
    main()
