#!/usr/bin/env bash
# Issue 15 part 5, tuning: the no-rollout baselines that were not competent in the first look
# (scripts/competence.sh; docs/results.md "Competence of the no-rollout baselines"), one change
# at a time from the defaults, 5 seeds each (10 for DDPG at its longer budget), greedy
# evaluation of 5 episodes after every 20th training episode on a separately seeded env.
#   Dyna-Q, Acrobot-v1, 200 episodes (the first look's 100 never reached the goal greedily):
#     defaults; a slower target copy (1000 steps); a wider Q (128); a smaller Q learning rate
#     (5e-4); faster exploration decay (0.9 per episode); a larger batch (64). Round 2: the
#     wider Q with the smaller learning rate, a still wider Q (256), the wider Q for 300 episodes.
#   DDPG, Pendulum-v1, 100 episodes (the first look's 60 met -200 in 6 of 10 seeds).
# Resumable (each main resumes its folder). Then the table of competence_table.py.
#   scripts/competence_tuning.sh [out root, default runs/competence_tuning] [config names...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out="${1:-runs/competence_tuning}"
shift || true
bash scripts/build.sh
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
acrobot=(--env Acrobot-v1 --episodes 200 --seeds 5 --eval-every 20)
declare -A args=(
  [dynaq_Acrobot-v1_defaults]="--agent dynaq ${acrobot[*]}"
  [dynaq_Acrobot-v1_target1000]="--agent dynaq:target_update_every=1000 ${acrobot[*]}"
  [dynaq_Acrobot-v1_q128]="--agent dynaq:q_hidden=128 ${acrobot[*]}"
  [dynaq_Acrobot-v1_qlr5e-4]="--agent dynaq:q_lr=0.0005 ${acrobot[*]}"
  [dynaq_Acrobot-v1_eps0.9]="--agent dynaq:eps_decay=0.9 ${acrobot[*]}"
  [dynaq_Acrobot-v1_batch64]="--agent dynaq:batch=64 ${acrobot[*]}"
  # Round 2, from round 1's best (the wider Q; the smaller learning rate had the best seeds).
  [dynaq_Acrobot-v1_q128_qlr5e-4]="--agent dynaq:q_hidden=128:q_lr=0.0005 ${acrobot[*]}"
  [dynaq_Acrobot-v1_q256]="--agent dynaq:q_hidden=256 ${acrobot[*]}"
  [dynaq_Acrobot-v1_q128_300ep]="--agent dynaq:q_hidden=128 --env Acrobot-v1 --episodes 300 --seeds 5 --eval-every 20"
  # Confirmation of the chosen configuration on 10 seeds not used for tuning (100-109). The rule
  # (docs/results.md): the best median training return over the last 20%, the cheaper of two
  # within 1 point (q256 -92.3, q128 with lr 5e-4 -92.8: the latter).
  [dynaq_Acrobot-v1_q128_qlr5e-4_confirm]="--agent dynaq:q_hidden=128:q_lr=0.0005 --env Acrobot-v1 --episodes 200 --seeds 10 --first-seed 100 --eval-every 20"
  [ddpg_Pendulum-v1_100ep]="--agent ddpg --env Pendulum-v1 --episodes 100 --seeds 10 --eval-every 20"
)
declare -A criterion=([dynaq]=-100 [ddpg]=-200)
order=(dynaq_Acrobot-v1_defaults dynaq_Acrobot-v1_target1000 dynaq_Acrobot-v1_q128 dynaq_Acrobot-v1_qlr5e-4
       dynaq_Acrobot-v1_eps0.9 dynaq_Acrobot-v1_batch64 dynaq_Acrobot-v1_q128_qlr5e-4 dynaq_Acrobot-v1_q256
       dynaq_Acrobot-v1_q128_300ep dynaq_Acrobot-v1_q128_qlr5e-4_confirm ddpg_Pendulum-v1_100ep)
[ $# -gt 0 ] && order=("$@")
for name in "${order[@]}"; do
  [ -n "${args[$name]:-}" ] || { echo "competence_tuning.sh: configuration '$name' is unknown; expected one of ${!args[*]}" >&2; exit 2; }
done
mkdir -p "$out"
source scripts/study_lib.sh
for name in "${order[@]}"; do
  # Exit 1 (some runs diverged) goes on: the table counts them as not competent.
  # shellcheck disable=SC2086
  logged_run "$out" "$name" build/experiments/compare_agents ${args[$name]} --strategies none --eval-episodes 5 \
    --jobs 2 --no-plots --log-level warn --out "$out/$name"
done
tables=()
for name in "${order[@]}"; do tables+=("$name=${criterion[${name%%_*}]}"); done
/usr/bin/python3 experiments/competence_table.py "$out" "${tables[@]}"
