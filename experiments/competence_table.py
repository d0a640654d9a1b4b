#!/usr/bin/env python3
"""Competence of no-rollout baselines (issue 15 part 5): per configuration folder, the mean
greedy return of each seed's final evaluation (evaluations.csv, the last after_episode) against a
criterion, and the training return over the last 20% of the episodes against the same criterion
(counts, per seed, mean, median). A diverged run (a FAILED
file in its folder) counts among the seeds as not meeting the criterion.

  python3 experiments/competence_table.py ROOT NAME=CRITERION [NAME=CRITERION ...]
  python3 experiments/competence_table.py --self-test

ROOT/NAME is a compare_agents folder with a `none` strategy run with --eval-every. Plain
Python 3, standard library only. Bad input exits 2 naming the value, before anything is printed.
"""
import csv
import glob
import os
import statistics
import sys


def die(msg):
    print(f"competence_table: {msg}", file=sys.stderr)
    sys.exit(2)


def seed_of(path):
    return int(os.path.basename(path).rsplit("_", 1)[1])


def table(root, configs):
    rows = []
    for name, criterion in configs:
        runs = sorted(glob.glob(os.path.join(root, name, "none", "seed_*")), key=seed_of)
        if not runs:
            die(f"'{os.path.join(root, name, 'none')}' holds no seed_<n> runs; expected a compare_agents folder "
                "with the none strategy")
        finals, tails, seeds, failed = [], [], [], []
        for d in runs:
            ev_path, ep_path = os.path.join(d, "evaluations.csv"), os.path.join(d, "episodes.csv")
            if os.path.isfile(os.path.join(d, "FAILED")):
                failed.append(seed_of(d))  # diverged: counted, and not competent
                continue
            if not os.path.isfile(ep_path):
                continue  # a run still in progress
            if not os.path.isfile(ev_path):
                die(f"'{d}' has no evaluations.csv; expected runs made with --eval-every")
            ev = list(csv.DictReader(open(ev_path)))
            if not ev:
                die(f"'{ev_path}' has no evaluation; expected runs made with --eval-every")
            last = max(int(r["after_episode"]) for r in ev)
            finals.append(statistics.mean(float(r["return"]) for r in ev if int(r["after_episode"]) == last))
            ep = [float(r["return"]) for r in csv.DictReader(open(ep_path))]
            tails.append(statistics.mean(ep[-max(1, len(ep) // 5):]))
            seeds.append(seed_of(d))
        if not finals:
            die(f"'{os.path.join(root, name)}' has no complete run yet")
        met = sum(f >= criterion for f in finals)
        n = len(finals) + len(failed)
        diverged = f" ({len(failed)} diverged: seeds {', '.join(map(str, failed))})" if failed else ""
        met_t = sum(t >= criterion for t in tails)
        rows.append(f"| {name} | >= {criterion:g} | {met} of {n}{diverged} | {' '.join(f'{f:.0f}' for f in finals)} | "
                    f"{statistics.mean(finals):.1f} | {statistics.median(finals):.1f} | {met_t} of {n} | "
                    f"{' '.join(f'{t:.0f}' for t in tails)} | {statistics.mean(tails):.1f} | {statistics.median(tails):.1f} |")
    return ("| configuration | criterion | final greedy evaluation: seeds meeting it | per seed | mean | median "
            "| training return, last 20%: seeds meeting it | per seed | mean | median |\n"
            "|---|---|---|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")


def self_test():
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        # Seed 0 ends at -90 (its last evaluation, after episode 10, averages -80 and -100), seed 1
        # at -150; an earlier evaluation does not count. Training returns: 10 episodes each, the
        # last fifth (2 episodes) averaging -100 and -200.
        for seed, finals, tail in ((0, (-80, -100), -100), (1, (-150, -150), -200)):
            run = os.path.join(d, "cfg", "none", f"seed_{seed}")
            os.makedirs(run)
            with open(os.path.join(run, "evaluations.csv"), "w") as f:
                f.write("after_episode,index,return,length,terminated,truncated\n5,0,-500,500,0,1\n")
                f.write("".join(f"10,{i},{r},{-r},1,0\n" for i, r in enumerate(finals)))
            with open(os.path.join(run, "episodes.csv"), "w") as f:
                f.write("episode,return\n" + "".join(f"{e},{-300 if e < 8 else tail}\n" for e in range(10)))
        os.makedirs(os.path.join(d, "cfg", "none", "seed_2"))  # a run in progress: skipped
        text = table(d, [("cfg", -100.0)])
        row = "| cfg | >= -100 | 1 of 2 | -90 -150 | -120.0 | -120.0 | 1 of 2 | -100 -200 | -150.0 | -150.0 |"
        assert row in text, text
        # A diverged run counts among the seeds, as not meeting the criterion.
        os.makedirs(os.path.join(d, "cfg", "none", "seed_3"))
        open(os.path.join(d, "cfg", "none", "seed_3", "FAILED"), "w").write("diverged\n")
        text = table(d, [("cfg", -100.0)])
        assert "| cfg | >= -100 | 1 of 3 (1 diverged: seeds 3) | -90 -150 |" in text, text
    print("competence_table self-test: ok")


def main(argv):
    if argv == ["--self-test"]:
        self_test()
        return
    if len(argv) < 2:
        die("usage: competence_table.py ROOT NAME=CRITERION [NAME=CRITERION ...]")
    root = argv[0]
    if not os.path.isdir(root):
        die(f"'{root}' is not a folder; expected the root of the configuration folders")
    configs = []
    for a in argv[1:]:
        name, sep, c = a.rpartition("=")
        try:
            configs.append((name, float(c)))
        except ValueError:
            name = ""
        if not sep or not name:
            die(f"'{a}' is not NAME=CRITERION; expected e.g. dynaq_Acrobot-v1=-100")
    print(table(root, configs), end="")


if __name__ == "__main__":
    main(sys.argv[1:])
