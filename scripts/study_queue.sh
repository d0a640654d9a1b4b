#!/usr/bin/env bash
# The studies of issue 15 as one queue that a series of short sessions on fresh machines works
# through (docs/results.md). Each study resumes where it stopped; what a session finished is
# carried to the next one in docs/results/<study>/partial.tar.xz (scripts/study_snapshot.sh).
#   scripts/study_queue.sh restore   unpack every study's archive into runs/<study> (adds what the
#                                    folder lacks; refuses a folder that disagrees with it)
#   scripts/study_queue.sh run       run the studies in queue order, niced, each from a copy of
#                                    its script (runs/.<study>.sh), so a checkout may change
#                                    meanwhile; skips a study whose runs are all complete;
#                                    stops at the first study that fails (exit >= 2)
#   scripts/study_queue.sh save      pack every runs/<study> that holds a pinned commit
#   scripts/study_queue.sh status    complete runs per study, on disk and in its archive, and on
#                                    disk per block of 10 seeds (seed_<k>, k // 10)
# The queue, in order: the mechanism study, the Acrobot and Pendulum columns of the rule
# laboratory (before the CartPole-v1 blocks: those two envs had no rule data at all, while
# CartPole-v1 has its first 10 seeds), the simulated-loss scale test of the mechanism study's
# hypothesis (30 seeds: its 10-seed result, docs/results.md, needs 27 per arm), the Figure 2
# ablations (about 2.5-3 h of the queue, a whole part of the issue), their confirmatory test on
# fresh seeds 20-39 (80 runs, 101 min measured, beside a CI for 35 of them), the simulated-weight
# test on the same seeds (60 runs, 74 min measured, beside a CI for 40 of them; put before the
# CartPole-v1 blocks while block 2 was running, so that part 4b closed sooner), then the CartPole-v1 study (blocks 2-4 and the
# extras, about 12 h), then its three follow-ups, which read its runs: the repaired adaptive
# (70 runs), adaptive with a lowered simulated weight (40 runs, the cheaper question first) and
# the paper preset's flags one at a time (322 runs, about 3.1 h); last, the batch-or-total-weight
# pair of Figure 2's dips on fresh CartPole-v0 seeds (100 runs, about 2 h).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
queue=(study_mechanism_v1 study_rules study_sim_scale_v1 study_figure2 study_figure2_confirm study_figure2_simweight study_cartpole_v1
       study_sim_weight_v1 study_sim_scale_adaptive_v1 study_preset_switches_v1 study_figure2_batch_weight)
# Complete runs of a finished study at those arguments: the queue skips a study that has them
# all (its build, statistics and plots were made when it finished; docs/results/<study>/ keeps
# them). The CartPole-v1 study is always invoked.
declare -A expected=([study_mechanism_v1]=90 [study_rules]=240 [study_sim_scale_v1]=120 [study_figure2]=200
                     [study_figure2_confirm]=80 [study_figure2_simweight]=60 [study_sim_weight_v1]=70
                     [study_sim_scale_adaptive_v1]=40 [study_preset_switches_v1]=322
                     [study_figure2_batch_weight]=100)
# A study whose statistics are written after its last run is skipped only once they exist too
# (a kill between the two would otherwise leave them unwritten): a file its snapshot keeps.
declare -A final=([study_sim_weight_v1]=statistics.md [study_sim_scale_adaptive_v1]=statistics.md
                  [study_preset_switches_v1]=statistics.md [study_figure2_batch_weight]=statistics.md)
declare -A args=([study_mechanism_v1]="10" [study_cartpole_v1]="40 20" [study_rules]="" [study_sim_scale_v1]="30"
                 [study_figure2]="20" [study_figure2_confirm]="20" [study_figure2_simweight]="" [study_sim_weight_v1]=""
                 [study_sim_scale_adaptive_v1]="" [study_preset_switches_v1]="" [study_figure2_batch_weight]="")

archive() { echo "docs/results/$1/partial.tar.xz"; }
complete_runs() { [ -d "$1" ] || { echo 0; return; }; find "$1" -name episodes.csv | wc -l; }
# by_block FOLDER: "seeds 0-9 N, 10-19 N, ..." over FOLDER's complete runs (a study's blocks).
by_block() {
  [ -d "$1" ] || return 0
  find "$1" -path '*/seed_*/episodes.csv' | sed -n 's|.*/seed_\([0-9]*\)/episodes.csv$|\1|p' |
    awk '{ n[int($1 / 10)]++ } END { for (b in n) print b, n[b] }' | sort -n |
    awk '{ printf "%s%d-%d %d", (NR > 1 ? ", " : "seeds "), $1 * 10, $1 * 10 + 9, $2 } END { if (NR) print "" }'
}

[ $# -eq 1 ] || { echo "study_queue.sh: expected one command (restore, run, save or status), got $#" >&2; exit 2; }
case "$1" in
  restore)
    # A restore adds what a folder lacks and refuses one that disagrees: safe to repeat.
    rc=0
    for s in "${queue[@]}"; do
      a="$(archive "$s")"
      [ ! -f "$a" ] || bash scripts/study_snapshot.sh restore "$a" "runs/$s" || rc=2
    done
    exit "$rc"
    ;;
  run)
    mkdir -p runs
    for s in "${queue[@]}"; do
      done_runs=$(complete_runs "runs/$s")
      if [ -n "${expected[$s]:-}" ] && [ "$done_runs" -ge "${expected[$s]}" ] &&
         { [ -z "${final[$s]:-}" ] || [ -f "runs/$s/${final[$s]}" ]; }; then
        echo "study_queue.sh: $s is complete ($done_runs of ${expected[$s]} runs), skipped"
        continue
      fi
      cp "scripts/$s.sh" "runs/.$s.sh"
      echo "study_queue.sh: $s started $(date -u +%FT%TZ)"
      # shellcheck disable=SC2086  # the arguments are words
      rc=0
      nice -n 10 bash "runs/.$s.sh" "runs/$s" ${args[$s]} > "runs/$s.out" 2>&1 || rc=$?
      # Exit 1: the runs are done but a report or plot failed (runs/$s.out says which); go on.
      if [ "$rc" -gt 1 ]; then echo "study_queue.sh: $s failed, exit $rc (runs/$s.out); the queue stops" >&2; exit 1; fi
      echo "study_queue.sh: $s done $(date -u +%FT%TZ), exit $rc"
    done
    ;;
  save)
    # Every study is tried, so that one refusal (a dirty pin, a folder lacking archived runs)
    # does not leave the others unsaved at the end of a session.
    rc=0
    for s in "${queue[@]}"; do
      [ -f "runs/$s/.bin/commit" ] || continue
      bash scripts/study_snapshot.sh save "runs/$s" "$(archive "$s")" || rc=2
    done
    exit "$rc"
    ;;
  status)
    for s in "${queue[@]}"; do
      a="$(archive "$s")" packed=0
      [ ! -f "$a" ] || packed=$(tar --force-local -tJf "$a" | grep -c '/episodes.csv$' || true)
      echo "$s: $(complete_runs "runs/$s") complete runs in runs/$s, $packed in $a"
      b="$(by_block "runs/$s")"
      [ -z "$b" ] || echo "  $b"
    done
    ;;
  *) echo "study_queue.sh: command '$1' is invalid; expected restore, run, save or status" >&2; exit 2 ;;
esac
