#!/usr/bin/env python3
"""Sharded sweeps against the built mains (docs/cluster.md): N shard processes started at the
same moment into one folder, one of them by Slurm's array variables and one killed and
restarted, give per-run CSVs (all but the wall-clock columns) and an aggregate.csv (byte for
byte) identical to one process; --aggregate-only on an incomplete folder writes what is there,
lists the missing runs and exits 1; shard and whole invocations exclude each other; bad --shard
values exit 2 with nothing written; scripts/slurm/paper_full.sbatch, driven by a stand-in sbatch
that runs the array's tasks at once and then the dependent aggregate job, gives the same result
as one process. Standard library only.

  shards.py --main build/experiments/paper_cartpole --compare-runs experiments/compare_runs.py \
            --sbatch-script scripts/slurm/paper_full.sbatch
"""
import argparse
import fcntl
import os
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--main", required=True)
    ap.add_argument("--compare-runs", required=True)
    ap.add_argument("--sbatch-script", required=True)
    a = ap.parse_args()
    base = ["--strategies", "none,fixed1,fixed3,adaptive", "--seeds", "3", "--episodes", "3", "--no-plots",
            "--jobs", "1"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    for k in ("SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_MIN", "SLURM_ARRAY_TASK_MAX", "SLURM_ARRAY_TASK_COUNT",
              "SLURM_JOB_ID"):
        env.pop(k, None)
    tmp = tempfile.mkdtemp(prefix="ar_shards_")
    try:
        def run(extra, out, extra_env=None, timeout=900):
            p = subprocess.run([a.main] + base + ["--out", os.path.join(tmp, out)] + extra, capture_output=True,
                               text=True, env=dict(env, **(extra_env or {})), timeout=timeout)
            return p.returncode, p.stdout + p.stderr

        code, text = run([], "one")
        check(code == 0, f"one process: exit 0 (got {code}: {text[-300:]!r})")

        # Shard 0 of 3 killed mid-sweep; then its successor and the other two start together,
        # shard 2 chosen by Slurm's variables of an --array=1-3 job (task 3 is index 2).
        sharded = os.path.join(tmp, "sharded")
        victim_log = open(os.path.join(tmp, "victim.log"), "w")
        victim = subprocess.Popen([a.main] + base + ["--out", sharded, "--shard", "0/3"], env=env,
                                  stdout=victim_log, stderr=subprocess.STDOUT)
        # Killed once its first run is on disk, so it dies holding the claim of its second.
        deadline = time.time() + 300
        while time.time() < deadline and victim.poll() is None and not any(
                "episodes.csv" in fs for _, _, fs in os.walk(sharded)):
            time.sleep(0.05)
        victim.send_signal(signal.SIGKILL)
        victim.wait()
        victim_log.close()
        # The victim's finished runs are its CSVs on disk (the kill may fall between a CSV's
        # rename and its "done" log line).
        victim_done = {f"{os.path.basename(os.path.dirname(d))} seed {os.path.basename(d)[5:]}"
                       for d, _, fs in os.walk(sharded) if "episodes.csv" in fs}
        done = len(victim_done)
        check(1 <= done < 12, f"the killed shard left a partial sweep ({done} of 12 runs)")
        # What a writer killed between write and rename leaves, in a run nobody has finished.
        unfinished = next(os.path.join(sharded, s, f"seed_{n}") for n in range(3)
                          for s in ("adaptive", "fixed3", "fixed1", "none")
                          if not os.path.exists(os.path.join(sharded, s, f"seed_{n}", "episodes.csv")))
        os.makedirs(unfinished, exist_ok=True)
        planted = os.path.join(unfinished, "episodes.csv.tmp.AbC123")
        open(planted, "w").write("half")
        procs = [subprocess.Popen([a.main] + base + ["--out", sharded] + extra, env=dict(env, **extra_env),
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
                 for extra, extra_env in (
                     (["--shard", "0/3"], {}), (["--shard", "1/3"], {}),
                     ([], {"SLURM_ARRAY_TASK_ID": "3", "SLURM_ARRAY_TASK_MIN": "1", "SLURM_ARRAY_TASK_MAX": "3",
                           "SLURM_ARRAY_TASK_COUNT": "3"}))]
        outs = [p.communicate(timeout=900)[0] for p in procs]
        for i, p in enumerate(procs):
            check(p.returncode == 0, f"shard {i}/3: exit 0 (got {p.returncode}: {outs[i][-300:]!r})")
        check("shard 2/3" in outs[2], "the Slurm variables select shard 2/3")
        # Each run done by exactly one process: the three shards ran exactly what the killed one
        # had not finished, none twice.
        done_lines = [line.split("done: ")[1].split(" (")[0] for log_ in outs for line in log_.splitlines()
                      if "] done: " in line]
        check(len(done_lines) == len(set(done_lines)) and len(done_lines) + done == 12
              and not set(done_lines) & victim_done,
              f"every run done once ({done} by the killed shard, {len(done_lines)} done lines of the others, "
              f"{len(set(done_lines))} distinct, overlap {sorted(set(done_lines) & victim_done)})")
        check(not os.path.exists(planted), "a killed writer's temporary file is removed by the run's claimer")
        keys = [line.split("=")[0] for line in open(os.path.join(sharded, "config.toml"))]
        check("shard" not in keys and "aggregate-only" not in keys, f"a shard's config.toml names no shard ({keys})")
        check(not os.path.exists(os.path.join(sharded, "aggregate.csv")), "shards write no aggregate")
        tmp_left = [f for d, _, fs in os.walk(sharded) for f in fs if ".tmp." in f]
        check(not tmp_left, f"no temporary files left ({tmp_left})")
        code, text = run(["--aggregate-only"], "sharded")
        check(code == 0, f"--aggregate-only after all shards: exit 0 (got {code}: {text[-300:]!r})")
        p = subprocess.run([sys.executable, a.compare_runs, os.path.join(tmp, "one"), sharded], capture_output=True,
                           text=True)
        check(p.returncode == 0 and "12 runs compared, 0 differ" in p.stdout,
              f"every run identical to one process ({p.stdout.strip()})")
        agg = [open(os.path.join(d, "aggregate.csv")).read() for d in (os.path.join(tmp, "one"), sharded)]
        check(agg[0] == agg[1], "aggregate.csv byte-identical to one process")
        keys = [line.split("=")[0] for line in open(os.path.join(sharded, "config.toml"))]
        check("aggregate-only" not in keys, f"the aggregation's config.toml names no aggregate-only ({keys})")

        # An incomplete folder (a shard alone takes every unclaimed run, so one run is removed):
        # what is there is aggregated, the rest listed, exit 1.
        partial = os.path.join(tmp, "partial")
        shutil.copytree(sharded, partial)
        os.remove(os.path.join(partial, "fixed3", "seed_1", "episodes.csv"))
        code, text = run(["--aggregate-only"], "partial")
        summary = open(os.path.join(tmp, "partial", "summary.md")).read()
        check(code == 1 and "runs are missing" in text, f"--aggregate-only with runs missing: exit 1 ({code})")
        check("**Missing runs**" in summary and "- fixed3 seed 1" in summary.split("**Missing runs**")[1],
              "summary.md lists the missing run")
        check("| fixed3 | 2 |" in summary, "the missing run is not counted")

        # Whole and shard invocations exclude each other (the folder lock, shared by shards).
        lock = os.open(os.path.join(sharded, ".lock"), os.O_RDWR)
        fcntl.flock(lock, fcntl.LOCK_SH)
        code, text = run([], "sharded")
        check(code == 2 and "in use by another invocation" in text, f"a whole sweep while a shard runs: exit 2 ({code})")
        code, text = run(["--shard", "1/3"], "sharded")
        check(code == 0, f"a second shard beside a shard: exit 0 ({code}: {text[-200:]!r})")
        fcntl.flock(lock, fcntl.LOCK_UN)
        fcntl.flock(lock, fcntl.LOCK_EX)
        code, text = run(["--shard", "1/3"], "sharded")
        check(code == 2 and "not a shard" in text, f"a shard while a whole sweep runs: exit 2 ({code})")
        os.close(lock)

        # Bad values: exit 2, nothing written.
        for extra, extra_env, what in ((["--shard", "3/3"], {}, "I/N"), (["--shard", "1/0"], {}, "expected"),
                                       (["--shard", "x"], {}, "I/N"),
                                       (["--shard", "0/2", "--aggregate-only"], {}, "exclude each other"),
                                       (["--aggregate-only"], {}, "holds no sweep"),
                                       ([], {"SLURM_ARRAY_TASK_ID": "4", "SLURM_ARRAY_TASK_MIN": "0",
                                             "SLURM_ARRAY_TASK_MAX": "3", "SLURM_ARRAY_TASK_COUNT": "4"}, "SLURM"),
                                       ([], {"SLURM_ARRAY_TASK_ID": "2", "SLURM_ARRAY_TASK_MIN": "0",
                                             "SLURM_ARRAY_TASK_MAX": "6", "SLURM_ARRAY_TASK_COUNT": "4"}, "consecutive"),
                                       ([], {"SLURM_ARRAY_TASK_ID": "2"}, "four integers")):
            code, text = run(extra, "bad", extra_env)
            check(code == 2 and what in text, f"{extra} {extra_env}: exit 2 naming {what!r} (got {code}: {text[-200:]!r})")
            check(not os.path.exists(os.path.join(tmp, "bad")), f"{extra} {extra_env}: nothing written")

        # The job-array script under a stand-in sbatch: an --array submission runs its tasks at
        # once with Slurm's variables (ids 1..N, as --array=1-N would); the dependent submission
        # runs its --wrap command with sh afterwards. 3 shards, 2 seeds x 2 episodes.
        fake_bin = os.path.join(tmp, "bin")
        os.makedirs(fake_bin)
        with open(os.path.join(fake_bin, "sbatch"), "w") as f:
            f.write("""#!/usr/bin/env bash
set -euo pipefail
echo "sbatch $*" >> "$SBATCH_LOG"
array=""
while [[ "$1" == --* && "$1" != --wrap ]]; do
  case "$1" in --array=0-*) array=${1#--array=0-} ;; esac
  shift
done
if [ -n "$array" ]; then
  n=$(( array + 1 )); script=$1; shift
  pids=()
  for ((i = 1; i <= n; i++)); do
    SLURM_JOB_ID=$((100 + i)) SLURM_ARRAY_TASK_ID=$i SLURM_ARRAY_TASK_MIN=1 SLURM_ARRAY_TASK_MAX=$n \
      SLURM_ARRAY_TASK_COUNT=$n bash "$script" "$@" > "$SBATCH_LOG.task$i" 2>&1 &
    pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p" || echo "task failed" >> "$SBATCH_LOG"; done
  echo "41;fake"
else
  # Slurm runs --wrap with /bin/sh.
  sh -c "${@: -1}" > "$SBATCH_LOG.aggregate" 2>&1 || echo "aggregate failed" >> "$SBATCH_LOG"
  echo "42;fake"
fi
""")
        os.chmod(os.path.join(fake_bin, "sbatch"), 0o755)
        log = os.path.join(tmp, "sbatch.log")
        small = ["--strategies", "none,fixed1,adaptive"]
        senv = dict(env, PATH=fake_bin + os.pathsep + env["PATH"], SBATCH_LOG=log, SHARDS="3", SEEDS="2", EPISODES="2",
                    AR_MAIN=os.path.abspath(a.main))
        p = subprocess.run(["bash", os.path.abspath(a.sbatch_script), os.path.join(tmp, "slurm")] + small, capture_output=True,
                           text=True, env=senv, timeout=900, cwd=tmp)
        check(p.returncode == 0 and "submitted array 41 (3 tasks) and aggregate job 42" in p.stdout,
              f"paper_full.sbatch submits the array and the aggregate job ({p.returncode}: {(p.stdout + p.stderr)[-300:]!r})")
        submitted = open(log).read() if os.path.exists(log) else ""
        check("--dependency=afterany:41 " in submitted and "failed" not in submitted,
              f"the aggregate job waits for the whole array ({submitted!r})")
        # Run with sbatch instead of bash, or with a bad count: refused before anything is queued.
        for extra_env, what in (({"SLURM_JOB_ID": "7"}, "not with sbatch"), ({"SHARDS": "08"}, "SHARDS=08")):
            p = subprocess.run(["bash", os.path.abspath(a.sbatch_script), os.path.join(tmp, "slurm_bad")] + small,
                               capture_output=True, text=True, env=dict(senv, **extra_env), timeout=60, cwd=tmp)
            check(p.returncode == 2 and what in p.stderr, f"paper_full.sbatch with {extra_env}: exit 2 ({p.returncode}: {p.stderr!r})")
        p1 = subprocess.run([a.main, "--seeds", "2", "--episodes", "2", "--no-plots", "--out", os.path.join(tmp, "slurm_one")]
                            + small, capture_output=True, text=True, env=env, timeout=900)
        check(p1.returncode == 0, f"the same sweep in one process: exit 0 ({p1.returncode})")
        p = subprocess.run([sys.executable, a.compare_runs, os.path.join(tmp, "slurm_one"), os.path.join(tmp, "slurm")],
                           capture_output=True, text=True)
        check(p.returncode == 0 and "6 runs compared, 0 differ" in p.stdout, f"the array's runs match ({p.stdout.strip()})")
        agg = [os.path.join(tmp, d, "aggregate.csv") for d in ("slurm_one", "slurm")]
        check(all(os.path.exists(x) for x in agg) and open(agg[0]).read() == open(agg[1]).read(),
              "the aggregate job's aggregate.csv is byte-identical to one process")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{len(FAILURES)} failures")
    return 1 if FAILURES else 0


if __name__ == "__main__":
    sys.exit(main())
