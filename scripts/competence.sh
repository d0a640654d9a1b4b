#!/usr/bin/env bash
# Issue 15 part 5, first look: are the no-rollout baselines competent at the budgets the docs use?
# Each agent's `none` strategy at 10 seeds with greedy evaluation (5 episodes after every 10th
# training episode, a separately seeded env; evaluations.csv per run). Resumable (each main
# resumes its folder). Then per-seed final greedy returns against the criteria of
# docs/results.md ("Competence of the baselines").
#   scripts/competence.sh [out root, default runs/competence]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out="${1:-runs/competence}"
bash scripts/build.sh
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
common=(--strategies none --seeds 10 --eval-every 10 --eval-episodes 5 --jobs 2 --no-plots --log-level warn)
start=$(date +%s)
build/experiments/compare_agents --agent vlearning --env CartPole-v1 --episodes 100 --out "$out/vlearning_CartPole-v1" "${common[@]}" > /dev/null
build/experiments/compare_agents --agent dynaq --env CartPole-v1 --episodes 100 --out "$out/dynaq_CartPole-v1" "${common[@]}" > /dev/null
build/experiments/compare_agents --agent dynaq --env Acrobot-v1 --episodes 100 --out "$out/dynaq_Acrobot-v1" "${common[@]}" > /dev/null
build/experiments/compare_agents --agent ddpg --env Pendulum-v1 --episodes 60 --out "$out/ddpg_Pendulum-v1" "${common[@]}" > /dev/null
echo "competence.sh: runs done in $(( $(date +%s) - start )) s"
/usr/bin/python3 - "$out" <<'PY'
import csv, glob, os, statistics, sys
out = sys.argv[1]
criteria = {"vlearning_CartPole-v1": 475, "dynaq_CartPole-v1": 475, "dynaq_Acrobot-v1": -100, "ddpg_Pendulum-v1": -200}
print("| agent, env | criterion (final greedy evaluation) | seeds meeting it | final greedy return per seed | mean | training return, last 20% (mean) |")
print("|---|---|---|---|---|---|")
for name, c in criteria.items():
    finals, tails = [], []
    for d in sorted(glob.glob(os.path.join(out, name, "none", "seed_*")), key=lambda p: int(p.rsplit("_", 1)[1])):
        ev = list(csv.DictReader(open(os.path.join(d, "evaluations.csv"))))
        last = max(int(r["after_episode"]) for r in ev)
        finals.append(statistics.mean(float(r["return"]) for r in ev if int(r["after_episode"]) == last))
        ep = [float(r["return"]) for r in csv.DictReader(open(os.path.join(d, "episodes.csv")))]
        tails.append(statistics.mean(ep[-max(1, len(ep) // 5):]))
    met = sum(f >= c for f in finals)
    print(f"| {name.replace('_', ', ')} | >= {c} | {met} of {len(finals)} | {' '.join(f'{f:.0f}' for f in finals)} | "
          f"{statistics.mean(finals):.1f} | {statistics.mean(tails):.1f} |")
PY
