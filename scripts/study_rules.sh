#!/usr/bin/env bash
# Issue 15 part 4d, the rule laboratory on Acrobot-v1 (Dyna-Q) and Pendulum-v1 (DDPG); the
# CartPole-v1 (V-learning) column runs inside scripts/study_cartpole_v1.sh, on the same seeds and
# binary as that study's primary arms. Per env, 10 seeds (0-9) of:
#   none, fixed1, fixed5, adaptive, random-stop matched to adaptive's mean horizon (as in
#   study_cartpole_v1.sh: measured once from adaptive's seeds 0-9, <out>/<env>/matched_horizon.txt),
#   mbpo, macura, m2ac, infoprop, steve, each at the defaults of docs/rollout-rules.md.
# The agents and budgets are those the competence check found competent (docs/results.md,
# "Tuning the baselines"): Dyna-Q `dynaq:q_hidden=128:q_lr=0.0005` for 200 episodes with f 32
# wide; DDPG at its defaults for 100 episodes. On Acrobot f's width is also measured: fixed5 and
# adaptive with f 8 and 64 wide (<out>/acrobot_f8, <out>/acrobot_f64).
# Statistics per env (<out>/<env>/statistics.md): every arm against none and against random-stop,
# Holm over the pairs of each metric, IQM, probability of improvement, performance profiles.
# Resumable (checkpoints every 10 episodes); the binary is pinned in <out>/.bin.
#   scripts/study_rules.sh [out, default runs/study_rules] [envs: acrobot pendulum]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out="${1:-runs/study_rules}"
shift || true
envs=("$@")
[ ${#envs[@]} -gt 0 ] || envs=(acrobot pendulum)
declare -A flags=(
  [acrobot]="--agent dynaq:q_hidden=128:q_lr=0.0005 --env Acrobot-v1 --model-hidden 32 --episodes ${STUDY_EPISODES:-200}"
  [pendulum]="--agent ddpg --env Pendulum-v1 --episodes ${STUDY_EPISODES:-100}"
)
declare -A threshold=([acrobot]=-100 [pendulum]=-200)
declare -A detect=([acrobot]=10 [pendulum]=20)
for e in "${envs[@]}"; do
  [ -n "${flags[$e]:-}" ] || { echo "study_rules.sh: env '$e' is unknown; expected acrobot or pendulum" >&2; exit 2; }
done
source scripts/study_lib.sh
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
# STUDY_EPISODES and STUDY_SEEDS shorten the study, for a smoke test of this script only.
seeds="${STUDY_SEEDS:-10}"
pin_binary "$out" compare_agents
bin="$out/.bin/compare_agents"

run() {  # folder, strategies, extra flags...
  local dir="$1" strategies="$2"
  shift 2
  logged_run "$out" "$dir --strategies $strategies $*" "$bin" "$@" --seeds "$seeds" --strategies "$strategies" --jobs 2 \
    --checkpoint-every 10 --log-level warn --plot-script "$root/experiments/plot_returns.gp" --out "$out/$dir"
}

rules="mbpo,macura,m2ac,infoprop,steve"
for e in "${envs[@]}"; do
  # shellcheck disable=SC2086
  run "$e" adaptive ${flags[$e]}
  matched_horizon "$out/$e" "$seeds" 20
  rs="random-stop:mean=$matched"
  # shellcheck disable=SC2086
  run "$e" "none,fixed1,fixed5,adaptive,$rs,$rules" ${flags[$e]}
  if [ "$e" = acrobot ]; then
    for w in 8 64; do
      # shellcheck disable=SC2086
      run "acrobot_f$w" fixed5,adaptive ${flags[$e]/--model-hidden 32/--model-hidden $w}
    done
  fi
  pairs=""
  for s in fixed1 fixed5 adaptive "$rs" ${rules//,/ }; do
    pairs+="$s:none,"
    [ "$s" = "$rs" ] || pairs+="$s:$rs,"
  done
  episodes=$(sed -n 's/^episodes \([0-9]*\)$/\1/p' "$out/$e/config.txt")
  /usr/bin/python3 experiments/strategy_differences.py "$out/$e" --report --threshold "${threshold[$e]}" \
    --window $((episodes < 10 ? episodes : 10)) --detect "${detect[$e]}" --write "$out/$e" --pairs "${pairs%,}" > /dev/null
done
echo "study_rules.sh: statistics in $out/<env>/statistics.md"
