#!/usr/bin/env python3
"""The hostile-user table of the reliability issue, rerun against the built mains: every bad
input exits 2 with a message naming the value and what was expected, and leaves nothing
behind (the --out folder it names is not created); a sweep with a diverging run exits 1 and
records the run as failed; two invocations on one folder never mix; a resume cleans up after a
killed writer and redoes runs whose CSV does not validate. Standard library only.

  hostile_inputs.py --bin-dir build/experiments --examples-dir build/examples --diverging build/tests/diverging_agent
"""
import argparse
import csv
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

FAILURES = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        FAILURES.append(what)


def run(cmd, cwd, env=None):
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env, timeout=600)
    return p.returncode, p.stdout + p.stderr, p.stdout


def expect_bad(name, cmd, pattern, cwd, out=None, stdout_empty=False, env=None):
    code, text, stdout = run(cmd, cwd, env)
    check(code == 2, f"{name}: exit 2 (got {code})")
    check(re.search(pattern, text) is not None, f"{name}: message matches /{pattern}/ (got: {text.strip()[-300:]!r})")
    check(len(re.findall(r"\d{40,}", text)) == 0, f"{name}: no absurdly long numbers in the message")
    if out is not None:
        check(not os.path.exists(os.path.join(cwd, out)), f"{name}: nothing written ({out} absent)")
    if stdout_empty:
        check(stdout == "", f"{name}: nothing printed on stdout")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin-dir", required=True)
    ap.add_argument("--examples-dir", required=True)
    ap.add_argument("--diverging", required=True)
    a = ap.parse_args()
    paper = os.path.abspath(os.path.join(a.bin_dir, "paper_cartpole"))
    compare = os.path.abspath(os.path.join(a.bin_dir, "compare_agents"))
    bench = os.path.abspath(os.path.join(a.bin_dir, "bench_vlearning"))
    fit = os.path.abspath(os.path.join(a.bin_dir, "fit_models"))
    replay = os.path.abspath(os.path.join(a.bin_dir, "env_replay"))
    tutorial = os.path.abspath(os.path.join(a.examples_dir, "tutorial_agent"))
    diverging = os.path.abspath(a.diverging)
    tmp = tempfile.mkdtemp(prefix="ar_hostile_")
    small = ["--seeds", "1", "--episodes", "2", "--no-plots"]
    try:
        # 1. Divergent or absurd hyperparameters are refused before anything runs.
        for lr in ["inf", "1e12", "1e30", "1e400", "1e3", "nan", "0", "-1"]:
            expect_bad(f"paper_cartpole --lr {lr}", [paper, "--strategies", "none", "--lr", lr, "--out", "r"] + small,
                       r"lr", tmp, out="r")
        expect_bad("compare_agents dynaq:q_lr=5", [compare, "--agent", "dynaq:q_lr=5", "--out", "r"] + small, r"q_lr", tmp, out="r")
        # A bad AR_KERNEL_ISA (models/kernels/isa.h) is refused before the output folder exists.
        bad_isa = dict(os.environ, AR_KERNEL_ISA="avx3")
        for name, main in [("paper_cartpole", paper), ("compare_agents", compare)]:
            expect_bad(f"{name} AR_KERNEL_ISA=avx3", [main, "--strategies", "none", "--out", "r"] + small,
                       r"AR_KERNEL_ISA='avx3' is invalid; expected auto, avx512, avx2 or generic", tmp, out="r", env=bad_isa)
        # 3. Integers: no clamping, wrapping or overflow; ranges printed readably.
        expect_bad("--seeds 1e20", [paper, "--seeds", "99999999999999999999", "--out", "r", "--no-plots"],
                   r"--seeds.*not in range 1 to 1000000", tmp, out="r")
        expect_bad("--seeds 0", [paper, "--seeds", "0", "--out", "r", "--no-plots"], r"not in range 1 to 1000000", tmp, out="r")
        expect_bad("--first-seed INT64_MAX", [paper, "--first-seed", "9223372036854775807", "--seeds", "2", "--out", "r", "--no-plots"],
                   r"--first-seed.*not in range", tmp, out="r")
        expect_bad("compare_agents --first-seed INT64_MAX", [compare, "--first-seed", "9223372036854775807", "--out", "r", "--no-plots"],
                   r"--first-seed.*not in range", tmp, out="r")
        expect_bad("bench_vlearning --seed -1", [bench, "--seed", "-1"], r"--seed.*not in range 0", tmp)
        expect_bad("fit_models --seed -1", [fit, "--seed", "-1", "--out", "r"], r"--seed.*not in range 0", tmp, out="r")
        expect_bad("tutorial_agent --seed -1", [tutorial, "--seed", "-1"], r"--seed.*not in range 0", tmp)
        # 4. Checks come before state or compute.
        expect_bad("paper_cartpole --env Pendulum-v1", [paper, "--env", "Pendulum-v1", "--out", "r"] + small,
                   r"action space must be discrete", tmp, out="r")
        expect_bad("paper_cartpole --particles 1e9", [paper, "--particles", "1000000000", "--out", "r"] + small,
                   r"needs about .* GiB .*expected at most 16 GiB", tmp, out="r")
        expect_bad("paper_cartpole --particles 1e9 (float text)", [paper, "--particles", "1e9", "--out", "r"] + small,
                   r"--particles", tmp, out="r")
        expect_bad("compare_agents --model-hidden 1e9", [compare, "--model-hidden", "1000000000", "--out", "r"] + small,
                   r"--model-hidden.*not in range", tmp, out="r")
        expect_bad("paper_cartpole --out ''", [paper, "--out", ""] + small, r"--out '' is invalid", tmp)
        with open(os.path.join(tmp, "a_file"), "w") as f:
            f.write("x")
        expect_bad("paper_cartpole --out under a file", [paper, "--strategies", "none", "--out", "a_file/r"] + small,
                   r"cannot be created", tmp)
        expect_bad("paper_cartpole bad --plot-script", [paper, "--strategies", "none", "--seeds", "1", "--episodes", "2",
                                                        "--plot-script", "nope.gp", "--out", "r"],
                   r"--plot-script 'nope.gp' is not a readable file", tmp, out="r")
        expect_bad("compare_agents bad --plot-script", [compare, "--plot-script", "nope.gp", "--out", "r", "--seeds", "1",
                                                        "--episodes", "2"],
                   r"--plot-script 'nope.gp' is not a readable file", tmp, out="r")
        expect_bad("bench_vlearning --threads 100000", [bench, "--threads", "100000"], r"--threads.*not in range 1 to 256", tmp)
        expect_bad("env_replay 1e300 state", [replay, "--state", "0,0,0,1e300", "--actions", "1,1"],
                   r"step 1 from --state leaves the finite range", tmp, stdout_empty=True)
        expect_bad("tutorial_agent --episodes 0", [tutorial, "--episodes", "0"], r"--episodes.*not in range", tmp)
        expect_bad("tutorial_agent --bogus", [tutorial, "--bogus"], r"--bogus", tmp)
        expect_bad("tutorial_agent steve", [tutorial, "--strategy", "steve", "--episodes", "1"], r"expands value targets", tmp)

        # The paper-faithful switches (issue 15) are checked like every other flag.
        expect_bad("paper_cartpole --sim-update min", [paper, "--sim-update", "min", "--out", "r"] + small,
                   r"sim update 'min'.*n", tmp, out="r")
        expect_bad("compare_agents --sim-update sometimes", [compare, "--sim-update", "sometimes", "--out", "r"] + small,
                   r"expected full, min:n=N, weight or scale:x=F", tmp, out="r")
        expect_bad("paper_cartpole --rollout-termination oracle", [paper, "--rollout-termination", "oracle", "--out", "r"] + small,
                   r"--rollout-termination", tmp, out="r")
        expect_bad("paper_cartpole --terminal-aware-q maybe", [paper, "--terminal-aware-q", "maybe", "--out", "r"] + small,
                   r"--terminal-aware-q", tmp, out="r")
        expect_bad("compare_agents dynaq --terminal-aware-q", [compare, "--agent", "dynaq", "--terminal-aware-q", "off",
                                                              "--out", "r"] + small,
                   r"--terminal-aware-q is V-learning's", tmp, out="r")
        expect_bad("paper_cartpole --preset fancy", [paper, "--preset", "fancy", "--out", "r"] + small, r"--preset", tmp, out="r")

        # --preset paper sets every switch not given, and config.txt records what was used.
        for extra, want in [([], {"terminal_aware_q 0", "refit_dynamics_every 0", "rollout_termination none"}),
                            (["--terminal-aware-q", "on", "--rollout-termination", "learned", "--sim-update", "min:n=4"],
                             {"terminal_aware_q 1", "refit_dynamics_every 0", "rollout_termination learned",
                              "sim_update min:n=4"})]:
            out = os.path.join(tmp, "preset" + str(len(extra)))
            code, text, _ = run([paper, "--preset", "paper", "--strategies", "fixed1", "--out", out] + extra + small, tmp)
            check(code == 0, f"paper_cartpole --preset paper {' '.join(extra)}: exit 0 (got {code}: {text[-300:]!r})")
            lines = set(open(os.path.join(out, "config.txt")).read().splitlines())
            check(want <= lines, f"--preset paper {' '.join(extra)}: config.txt has {sorted(want - lines)}")
        # --config: the resolved config.toml of a folder repeats its runs exactly; bad files exit 2.
        def episodes_without_clock(folder):
            rows = {}
            for root, _, files in os.walk(folder):
                if "episodes.csv" in files:
                    with open(os.path.join(root, "episodes.csv")) as f:
                        rows[os.path.relpath(root, folder)] = [
                            {k: v for k, v in r.items() if k not in ("wall_seconds", "steps_per_s")} for r in csv.DictReader(f)]
            return rows
        for exe, extra in [(paper, ["--preset", "paper", "--strategies", "fixed1", "--lr", "0.002"]),
                           (compare, ["--agent", "dynaq:q_lr=0.002", "--strategies", "none,fixed1", "--sim-update", "weight"])]:
            name = os.path.basename(exe)
            first, again = os.path.join(tmp, name + "_cfg1"), os.path.join(tmp, name + "_cfg2")
            code, text, _ = run([exe, "--out", first] + extra + small, tmp)
            check(code == 0, f"{name} {' '.join(extra)}: exit 0 (got {code}: {text[-300:]!r})")
            code, text, _ = run([exe, "--config", os.path.join(first, "config.toml"), "--out", again], tmp)
            check(code == 0, f"{name} --config <out>/config.toml: exit 0 (got {code}: {text[-300:]!r})")
            a, b = episodes_without_clock(first), episodes_without_clock(again)
            check(len(a) > 0 and a == b, f"{name} --config <out>/config.toml repeats the runs bit for bit ({len(a)} runs)")
        # A written config.toml names its preset and only the real overrides: read back with
        # another --preset, the switches follow that preset.
        represet = os.path.join(tmp, "represet")
        code, text, _ = run([paper, "--config", os.path.join(tmp, "paper_cartpole_cfg1", "config.toml"), "--preset", "defaults",
                             "--out", represet], tmp)
        check(code == 0, f"--config <paper-preset run> --preset defaults: exit 0 (got {code}: {text[-300:]!r})")
        lines = set(open(os.path.join(represet, "config.txt")).read().splitlines())
        check({"terminal_aware_q 1", "refit_dynamics_every 100"} <= lines and not any(l.startswith("rollout_termination") for l in lines),
              f"--config <paper-preset run> --preset defaults: the defaults' switches ({sorted(lines)})")
        expect_bad("compare_agents vlearning key and --terminal-aware-q", [compare, "--agent", "vlearning:terminal_aware_q=1",
                                                                          "--terminal-aware-q", "off", "--out", "r"] + small,
                   r"both given", tmp, out="r")
        with open(os.path.join(tmp, "bad.toml"), "w") as f:
            f.write("seeds = 2\nlearning-rate = 0.1\n")
        expect_bad("paper_cartpole --config with an unknown key", [paper, "--config", "bad.toml", "--out", "r"],
                   r"learning-rate", tmp, out="r")
        with open(os.path.join(tmp, "bad2.toml"), "w") as f:
            f.write("seeds = 0\n")
        expect_bad("compare_agents --config with a bad value", [compare, "--config", "bad2.toml", "--out", "r"],
                   r"--seeds.*not in range", tmp, out="r")
        expect_bad("paper_cartpole --config missing", [paper, "--config", "nope.toml", "--out", "r"], r"nope.toml", tmp, out="r")

        # The default gnuplot scripts are found next to the executables, not in the source tree.
        for exe, script in [(paper, "plot_paper_cartpole.gp"), (compare, "plot_returns.gp")]:
            _, text, _ = run([exe, "--help"], tmp)
            m = re.search(r"--plot-script TEXT=(\S+)", text)
            check(m is not None and m.group(1).endswith("/share/adaptive_rollout/" + script) and os.path.isfile(m.group(1)),
                  f"{os.path.basename(exe)}: default --plot-script under share/adaptive_rollout exists ({m and m.group(1)})")
        # Each run's episodes also as JSON lines, the same rows as its CSV.
        run_dir = os.path.join(tmp, "preset0", "fixed1", "seed_0")
        rows = [json.loads(line) for line in open(os.path.join(run_dir, "episodes.jsonl"))]
        with open(os.path.join(run_dir, "episodes.csv")) as f:
            csv_rows = list(csv.DictReader(f))
        check(len(rows) == len(csv_rows) == 2 and all(r["strategy"] == "fixed1" and r["seed"] == 0 for r in rows),
              "episodes.jsonl: one object per episode with strategy and seed")
        check(all(float(c["return"]) == r["return"] and int(c["length"]) == r["length"] for r, c in zip(rows, csv_rows)),
              "episodes.jsonl: returns and lengths equal the CSV's")

        # 2. Two invocations on one folder, started at the same moment: one runs, one is refused.
        in_use_seen = 0
        for attempt in range(3):
            out = os.path.join(tmp, f"shared{attempt}")
            # Long enough (a few seconds) that the second start meets the first one's lock.
            procs = [subprocess.Popen([paper, "--strategies", "none,fixed1", "--lr", lr, "--out", out, "--jobs", "1",
                                       "--seeds", "1", "--episodes", "20", "--no-plots"],
                                      cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
                     for lr in ["0.001", "0.01"]]
            results = [(p.wait(timeout=600), p.stdout.read()) for p in procs]
            codes = sorted(c for c, _ in results)
            refused = [t for c, t in results if c == 2]
            check(codes == [0, 2], f"concurrent invocations {attempt}: one exit 0, one exit 2 (got {codes})")
            # Refused by the lock while the first runs, or (had it already finished) by its config.
            check(bool(refused) and ("in use by another invocation" in refused[0] or "different configuration" in refused[0]),
                  f"concurrent invocations {attempt}: the second is refused with a clear message")
            in_use_seen += bool(refused) and "in use by another invocation" in refused[0]
            if codes == [0, 2]:
                winner_lr = ["0.001", "0.01"][[c for c, _ in results].index(0)]
                config = open(os.path.join(out, "config.txt")).read()
                check(f"\nlr {winner_lr}\n" in config, f"concurrent invocations {attempt}: config.txt is the winner's")

        # Whether the race above met the lock depends on scheduling (on a loaded machine the first
        # run can finish before the second starts; then its config refuses the second), so the
        # lock's own refusal is checked without a race: a second invocation starts while the
        # first is known to hold the folder's flock (/proc/locks, read without taking it).
        print(f"info concurrent invocations: the race met the lock in {in_use_seen} of 3")
        out = os.path.join(tmp, "held")
        holder = subprocess.Popen([paper, "--strategies", "none", "--out", out, "--jobs", "1", "--seeds", "1",
                                   "--episodes", "100000", "--no-plots"], cwd=tmp, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)
        try:
            held = False
            deadline = time.time() + 120
            while not held and holder.poll() is None and time.time() < deadline:
                try:
                    inode = os.stat(os.path.join(out, ".lock")).st_ino
                    with open("/proc/locks") as f:
                        rows = (line.split() for line in f)
                        held = any(len(w) > 5 and w[1] == "FLOCK" and w[4] == str(holder.pid) and
                                   w[5].endswith(f":{inode}") for w in rows)
                except FileNotFoundError:
                    pass
                if not held:
                    time.sleep(0.05)
            check(held, "a running invocation holds its folder's lock (/proc/locks)")
            code, text, _ = run([paper, "--strategies", "none", "--lr", "0.01", "--out", out, "--jobs", "1",
                                 "--seeds", "1", "--episodes", "20", "--no-plots"], tmp)
            check(code == 2 and "in use by another invocation" in text,
                  f"an invocation on a folder another one holds is refused by the lock (got {code}: {text.strip()[-200:]!r})")
        finally:
            holder.terminate()
            holder.wait(timeout=60)

        # 1. A diverged run is a failed run: recorded, the sweep goes on, exit 1 listing it.
        out = os.path.join(tmp, "diverge")
        cmd = [diverging, "--agent", "diverging:at=5", "--strategies", "none,fixed1", "--seeds", "2", "--episodes", "3",
               "--no-plots", "--out", out]
        code, text, _ = run(cmd, tmp)
        check(code == 1, f"diverging sweep: exit 1 (got {code})")
        check(re.search(r"fixed1 seed 0: test loss is nan .*\(episode 0, env step 5\)", text) is not None,
              "diverging sweep: the failed runs are listed with quantity, episode and step")
        for seed in (0, 1):
            check(os.path.exists(os.path.join(out, "fixed1", f"seed_{seed}", "FAILED")), f"diverging sweep: FAILED marker seed {seed}")
            check(os.path.exists(os.path.join(out, "none", f"seed_{seed}", "episodes.csv")), f"diverging sweep: none seed {seed} completed")
        summary = open(os.path.join(out, "summary.md")).read()
        check("| fixed1 | 0 + 2 failed |" in summary and "**Failed runs**" in summary, "diverging sweep: summary shows the failures")
        code, text, _ = run(cmd, tmp)
        check(code == 1 and "failed in an earlier invocation" in text, "diverging sweep resumed: still failed, not rerun")

        # 5. Resume hygiene: a killed writer's temporary file is removed; a CSV with duplicate
        # episode ids is redone.
        stale = os.path.join(out, "none", "seed_0", "episodes.csv.tmp.Zz9Yy8")
        with open(stale, "w") as f:
            f.write("half")
        path = os.path.join(out, "none", "seed_1", "episodes.csv")
        rows = list(csv.reader(open(path)))
        rows[3][0] = "1"  # episode ids 0, 1, 1
        with open(path, "w") as f:
            csv.writer(f, lineterminator="\n").writerows(rows)
        code, text, _ = run(cmd, tmp)
        check(not os.path.exists(stale), "resume removes a stale temporary file")
        check("running it again" in text, "resume warns about the invalid CSV and reruns it")
        ids = [r[0] for r in list(csv.reader(open(path)))[1:]]
        check(ids == ["0", "1", "2"], f"the redone CSV has episodes 0..2 (got {ids})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if FAILURES:
        print(f"{len(FAILURES)} checks failed")
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
