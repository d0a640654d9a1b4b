# Shared pieces of the study scripts (sourced from the repository root, not run): a pinned
# binary, a logged invocation, a matched mean (random-stop's horizon), a check that runs are
# complete, the opening of the paper_cartpole studies and of the CartPole-v1 study's follow-ups,
# and the copies of a finished study's reports.

# Every study computes with the kernels' AVX2 builds, on any CPU that has AVX2 (the binary keeps
# libtorch's own kernels at AVX2 too: models/kernels/isa.h), and with OpenBLAS's Haswell kernels
# (OpenBLAS 0.3.21 takes them on the Zen 5 this project ran on and, as its "Zen" target, on the
# Zen 3: the two reproduced each other's runs; a CPU it takes for a SkylakeX would get others),
# so that blocks of one study run on machines with and without AVX-512 give the same floats. Binaries older than the cap ignore
# AR_KERNEL_ISA. On a CPU without AVX2 neither is forced (they could not run).
export AR_KERNEL_ISA="${AR_KERNEL_ISA:-avx2}"
if grep -qm1 -w avx2 /proc/cpuinfo 2>/dev/null && grep -qm1 -w fma /proc/cpuinfo 2>/dev/null; then
  export OPENBLAS_CORETYPE="${OPENBLAS_CORETYPE:-Haswell}"
fi

# cpu_label: "cpu <model name> (family F model M, avx512 yes|no), AR_KERNEL_ISA=<cap>,
# OPENBLAS_CORETYPE=<core>, OPENBLAS_L2_SIZE=<bytes>" (the machines so far set the last one in
# their environment; OpenBLAS may size its blocks by it).
cpu_label() {
  local name fam model avx512=no
  name="$(grep -m1 '^model name' /proc/cpuinfo 2>/dev/null | cut -d: -f2- | sed 's/^ *//')"
  fam="$(grep -m1 '^cpu family' /proc/cpuinfo 2>/dev/null | cut -d: -f2- | tr -d ' ')"
  model="$(grep -m1 '^model[[:space:]]*:' /proc/cpuinfo 2>/dev/null | cut -d: -f2- | tr -d ' ')"
  grep -qm1 avx512f /proc/cpuinfo 2>/dev/null && avx512=yes
  echo "cpu ${name:-unknown} (family ${fam:-?} model ${model:-?}, avx512 $avx512), AR_KERNEL_ISA=$AR_KERNEL_ISA, OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-unset}, OPENBLAS_L2_SIZE=${OPENBLAS_L2_SIZE:-unset}"
}

# pin_binary OUT NAME [COMMIT [FROM]]: makes OUT/.bin/NAME, built and copied from
# build/experiments on the first call only (its commit in OUT/.bin/commit: the full hash, "-dirty"
# appended when tracked files differ from it), so that a study spread over sessions is computed by
# one code version whatever lands meanwhile. Remove OUT/.bin only together with the runs it made.
# A folder restored by scripts/study_snapshot.sh has OUT/.bin/commit but no binary: that commit
# is then built in a temporary git worktree (Release, as scripts/build.sh does) and NAME copied;
# the worktree is removed whether or not the build succeeds.
# COMMIT pins the study to that commit instead of the checkout (a study that must compute with
# another study's code): OUT/.bin/commit is written with its full hash, or, if it exists, must name
# the same commit. FROM is another study's folder: its FROM/.bin/NAME is copied when FROM/.bin/commit
# names the same commit, which saves the build.
pin_binary() {
  local bin="$1/.bin/$2" commit hash tmpd rc
  if [ -n "${3:-}" ]; then
    hash="$(git rev-parse --verify -q "$3^{commit}" 2>/dev/null || true)"
    [ -n "$hash" ] || {
      echo "pin_binary: COMMIT '$3' is not a commit of this repository; expected a commit hash to pin $1 to" >&2
      exit 2; }
    if [ -f "$1/.bin/commit" ]; then
      [ "$(cat "$1/.bin/commit")" = "$hash" ] || {
        echo "pin_binary: $1/.bin/commit names '$(cat "$1/.bin/commit")'; expected the requested pin $hash" >&2
        exit 2; }
    else
      mkdir -p "$1/.bin"
      echo "$hash" > "$1/.bin/commit.tmp"
      mv "$1/.bin/commit.tmp" "$1/.bin/commit"
    fi
    if [ ! -x "$bin" ] && [ -n "${4:-}" ] && [ -x "$4/.bin/$2" ] &&
       [ "$(cat "$4/.bin/commit" 2>/dev/null)" = "$hash" ]; then
      cp "$4/.bin/$2" "$bin.tmp"
      mv "$bin.tmp" "$bin"
    fi
  fi
  [ -x "$bin" ] && return 0
  if [ -f "$1/.bin/commit" ]; then
    commit="$(cat "$1/.bin/commit")"
    # A full or short hash, or git describe's <tag>-<n>-g<hash> of older pins.
    hash="$(git rev-parse --verify -q "$commit^{commit}" 2>/dev/null || git rev-parse --verify -q "${commit##*-g}^{commit}" 2>/dev/null || true)"
    [[ "$commit" != *-dirty && -n "$hash" ]] || {
      echo "pin_binary: $1/.bin/commit names '$commit', which is not a clean commit of this repository; expected the commit the study was pinned to" >&2
      exit 2; }
    tmpd="$(mktemp -d)" rc=0
    rm -f "$bin.tmp"
    # Chained with &&, not set -e (which a subshell tested by || ignores), so that the first
    # failing step ends the build and the clean-up below still runs.
    ( git worktree add --detach "$tmpd/src" "$hash" > /dev/null &&
      bash scripts/deps.sh &&
      cmake -S "$tmpd/src" -B "$tmpd/src/build" -DCMAKE_BUILD_TYPE=Release > /dev/null &&
      cmake --build "$tmpd/src/build" -j "$(nproc 2>/dev/null || echo 2)" --target "$2" > /dev/null &&
      cp "$tmpd/src/build/experiments/$2" "$bin.tmp" &&
      mv "$bin.tmp" "$bin" ) || rc=$?
    git worktree remove --force "$tmpd/src" > /dev/null 2>&1 || true
    git worktree prune
    rm -rf "$tmpd"
    [ "$rc" -eq 0 ] || { echo "pin_binary: building $2 at $hash failed (exit $rc)" >&2; exit 2; }
    return 0
  fi
  bash scripts/build.sh
  mkdir -p "$1/.bin"
  commit="$(git rev-parse HEAD 2>/dev/null || echo unknown)"
  git diff --quiet HEAD 2>/dev/null || commit="$commit-dirty"
  echo "$commit" > "$1/.bin/commit"
  cp "build/experiments/$2" "$bin.tmp"
  mv "$bin.tmp" "$bin"
}

# logged_run OUT LABEL COMMAND...: runs COMMAND (its stdout discarded) and appends "LABEL: <s> s,
# exit <rc> (commit <c>, end <UTC time>, <cpu>)" to OUT/invocations.txt, <c> being the pinned
# binary's commit (OUT/.bin/commit) or else the checkout's, <cpu> the CPU and the kernels' cap
# (cpu_label). Exit 1 (some runs failed: their FAILED files say why; the others stand) goes on;
# any other failure stops the script.
logged_run() {
  local out="$1" label="$2" start rc=0 commit
  shift 2
  start=$(date +%s)
  "$@" > /dev/null || rc=$?
  commit="$(cat "$out/.bin/commit" 2>/dev/null || git describe --always --dirty 2>/dev/null || echo unknown)"
  echo "$label: $(( $(date +%s) - start )) s, exit $rc (commit $commit, end $(date -u +%FT%TZ), $(cpu_label))" >> "$out/invocations.txt"
  [ "$rc" -le 1 ] || { echo "$(basename "$0"): $label exited $rc" >&2; exit "$rc"; }
}

# matched_value FILE ARGS...: sets `matched` to experiments/matched_horizon.py ARGS (a matched mean:
# a horizon, a weight), computed once and kept in FILE (the seeds it came from in
# FILE's <name>_source.txt beside it), so that later seeds and later calls use the same value. A
# failure prints the tool's reason, leaves neither file and stops the script.
matched_value() {
  local f="$1" src="${1%.txt}_source.txt"
  shift
  if [ ! -s "$f" ]; then
    /usr/bin/python3 experiments/matched_horizon.py "$@" > "$f.tmp" 2> "$src" || {
      cat "$src" >&2
      rm -f "$f.tmp" "$src"
      exit 2
    }
    mv "$f.tmp" "$f"
  fi
  matched="$(cat "$f")"
}

# matched_horizon FOLDER SEEDS CAP: sets `matched` to random-stop's mean matched to
# FOLDER/adaptive's seeds 0 .. SEEDS-1, kept in FOLDER/matched_horizon.txt (matched_value).
matched_horizon() { matched_value "$1/matched_horizon.txt" "$1/adaptive" "$2" "$3"; }

# need_runs [--diverged] WHO FOLDER FIRST N HINT: FOLDER/seed_FIRST .. seed_<FIRST+N-1> each
# complete (episodes.csv), else "WHO: FOLDER/seed_<k> is not complete (...); expected HINT" and
# exit 2, before anything is computed from them (a FAILED file's first line is quoted). With
# --diverged a diverged run (a FAILED file) passes too and is appended, one per line, to `failed`
# (once); an unfinished one stops with "... is neither complete nor diverged; expected HINT".
need_runs() {
  local diverged=0 k why
  [ "$1" != --diverged ] || { diverged=1; shift; }
  [[ "${3:-}" =~ ^[0-9]+$ && "${4:-}" =~ ^[1-9][0-9]*$ ]] || {
    echo "need_runs: FIRST '${3:-}' and N '${4:-}' are not a seed >= 0 and a count >= 1; expected e.g. need_runs WHO FOLDER 0 10 HINT" >&2
    exit 2; }
  for ((k = $3; k < $3 + $4; k++)); do
    [ -f "$2/seed_$k/episodes.csv" ] && continue
    if [ -f "$2/seed_$k/FAILED" ]; then
      if [ "$diverged" -eq 1 ]; then
        [[ "${failed:-}" == *"$2/seed_$k"$'\n'* ]] || failed+="$2/seed_$k"$'\n'
        continue
      fi
      why="$(head -1 "$2/seed_$k/FAILED")"
      echo "$1: $2/seed_$k is not complete (its FAILED file: ${why:-empty}); expected $5" >&2
    elif [ "$diverged" -eq 1 ]; then
      echo "$1: $2/seed_$k is neither complete nor diverged; expected $5" >&2
    else
      echo "$1: $2/seed_$k is not complete (not finished); expected $5" >&2
    fi
    exit 2
  done
}

# link_seeds DIR NAME FOLDER FIRST N: DIR/NAME/seed_<k> -> FOLDER/seed_<k> for the complete runs
# of seeds FIRST .. FIRST+N-1 (a report on some seeds of an arm; need_runs checks them first).
link_seeds() {
  local k
  mkdir -p "$1/$2"
  for ((k = $4; k < $4 + $5; k++)); do
    [ ! -f "$3/seed_$k/episodes.csv" ] || ln -sfn "$(realpath "$3/seed_$k")" "$1/$2/seed_$k"
  done
}

# link_arms OUT BASE DIR...: links every arm folder of OUT/DIR that holds runs (seed_*) into
# OUT/all, as <strategy> for DIR = BASE and <strategy>@<DIR> for the others, for one
# strategy_differences.py report over all of them.
link_arms() {
  local out="$1" base="$2" d s name
  shift 2
  mkdir -p "$out/all"
  for d in "$@"; do
    for s in "$out/$d"/*/; do
      s="$(basename "$s")"
      [ -n "$(ls "$out/$d/$s" | grep '^seed_' || true)" ] || continue
      name="$s"
      [ "$d" = "$base" ] || name="$s@$d"
      ln -sfn "$(realpath "$out/$d/$s")" "$out/all/$name"
    done
  done
}

# paper_study_setup NAME OUT SEEDS ENV EPISODES [FLAGS...]: the opening of the paper_cartpole
# study scripts (study_mechanism_v1.sh, study_sim_scale_v1.sh, study_figure2.sh). Checks SEEDS,
# pins paper_cartpole in OUT/.bin and sets `study_out`, `study_bin`, `episodes` (EPISODES, or
# STUDY_EPISODES for a smoke test of a script), `seeds` and `common`, every run's flags (FLAGS come right
# after --episodes, where those scripts have always put them: the runs' command lines stay the
# same). Then study_run adds one logged invocation.
paper_study_setup() {
  local name="$1" default_episodes="$5" env="$4"
  study_out="$2"
  seeds="$3"
  shift 5
  [[ "$seeds" =~ ^[1-9][0-9]*$ ]] || { echo "$name: seed count '$seeds' is not a positive integer; expected e.g. 10" >&2; exit 2; }
  export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
  pin_binary "$study_out" paper_cartpole
  study_bin="$study_out/.bin/paper_cartpole"
  episodes="${STUDY_EPISODES:-$default_episodes}"
  common=(--env "$env" --episodes "$episodes" "$@" --jobs 2 --checkpoint-every 10 --log-level warn
          --probe-states 256 --novelty-reference 512 --plot-script "$root/experiments/plot_paper_cartpole.gp")
}

# study_run FOLDER SEEDS STRATEGIES [FLAGS...]: one invocation of the pinned paper_cartpole
# into study_out/FOLDER, logged as "FOLDER --seeds N --strategies S [FLAGS]".
study_run() {
  local dir="$1" n="$2" strategies="$3"
  shift 3
  logged_run "$study_out" "$dir --seeds $n --strategies $strategies${*:+ $*}" \
    "$study_bin" "${common[@]}" --seeds "$n" --strategies "$strategies" --out "$study_out/$dir" "$@"
}

# The commit the CartPole-v1 study (scripts/study_cartpole_v1.sh) computes with from the rest of
# block 2 on (its OUT/.bin/history.txt): its follow-ups compute with it too, so that their runs
# and the study's are comparable run for run.
cv1_pin=aff488a194d7983a3e0be36e8b16ddf436370359
# cv1_study_setup OUT CV1 [FLAGS...]: the opening of a follow-up of the CartPole-v1 study, whose
# runs (folder CV1) it is compared with: the study's pinned binary (cv1_pin, copied from
# CV1/.bin when CV1 is pinned to it, else built) and its flags, then FLAGS (e.g. --preset
# defaults --sim-update weight). Sets study_out, study_bin, episodes (100, or STUDY_EPISODES for a
# smoke test) and common, like paper_study_setup; study_run then adds one logged invocation.
cv1_study_setup() {
  study_out="$1"
  local cv1="$2"
  shift 2
  export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
  pin_binary "$study_out" paper_cartpole "$cv1_pin" "$cv1"
  study_bin="$study_out/.bin/paper_cartpole"
  episodes="${STUDY_EPISODES:-100}"
  common=(--env CartPole-v1 --episodes "$episodes" --jobs 2 --checkpoint-every 10 --log-level warn
          --plot-script "$root/experiments/plot_paper_cartpole.gp" "$@")
}

# cv1_report DIR PAIRS: experiments/strategy_differences.py's report on PAIRS of the arms linked
# in DIR, written there, with the CartPole-v1 study's metrics (AUC, last 20%, episodes to a
# trailing mean of 475 over min(episodes, 10) episodes; `episodes` is the runs' length).
cv1_report() {
  /usr/bin/python3 experiments/strategy_differences.py "$1" --report --threshold 475 \
    --window $((episodes < 10 ? episodes : 10)) --detect 25 --write "$1" --pairs "$2" > /dev/null
}

# link_report WHO DIR FIRST N PAIRS NAME FOLDER [NAME FOLDER...]: the report of a CartPole-v1
# follow-up (names and folders are separate words: a random stop's holds '='). Links seeds
# FIRST .. FIRST+N-1 of each FOLDER as arm NAME into DIR (each checked first by need_runs
# --diverged: a diverged run is left out and appended to `failed`), then writes cv1_report's
# report on PAIRS there.
link_report() {
  local who="$1" dir="$2" first="$3" n="$4" pairs="$5"
  shift 5
  while [ $# -ge 2 ]; do
    need_runs --diverged "$who" "$2" "$first" "$n" "all $n runs of seeds $first-$((first + n - 1)) finished before the statistics"
    link_seeds "$dir" "$1" "$2" "$first" "$n"
    shift 2
  done
  cv1_report "$dir" "$pairs"
}

# keep_copies OUT DEST=SRC...: copies each OUT/SRC to OUT/DEST, in the order given, each through a
# temporary and a rename. A study's reports are written into link folders (OUT/all) that
# snapshots leave out; the copies are kept, and the last one is the file the queue
# (scripts/study_queue.sh) takes as the sign that the study is finished, so it is written last. A
# missing OUT/SRC stops the script (exit 2) before its copy and the ones after it.
keep_copies() {
  local out="$1" spec
  shift
  for spec in "$@"; do
    [ -f "$out/${spec#*=}" ] || {
      echo "keep_copies: $out/${spec#*=} does not exist; expected a report the study wrote" >&2
      exit 2; }
    cp "$out/${spec#*=}" "$out/${spec%%=*}.tmp"
    mv "$out/${spec%%=*}.tmp" "$out/${spec%%=*}"
  done
}
