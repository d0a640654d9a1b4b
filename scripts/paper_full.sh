#!/usr/bin/env bash
# The paper's full CartPole comparison: V-learning, 8 strategies x 20 seeds x 200 episodes,
# CartPole-v0, two runs at a time. Resumable: run it again after an interruption and it keeps the
# completed runs and redoes the unfinished ones. Each invocation appends its start, end and wall
# seconds to <out>/invocations.txt, so the total wall time over invocations can be summed.
#   scripts/paper_full.sh [out folder, default runs/paper_cartpole_20x200] [extra paper_cartpole flags]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out="${1:-runs/paper_cartpole_20x200}"
shift || true
bash scripts/build.sh
mkdir -p "$out"
start=$(date +%s)
echo "start $(date -u +%FT%TZ) commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)" >> "$out/invocations.txt"
set +e
build/experiments/paper_cartpole --seeds 20 --episodes 200 --jobs 2 --out "$out" "$@"
code=$?
set -e
end=$(date +%s)
echo "end $(date -u +%FT%TZ) exit $code wall_s $((end - start))" >> "$out/invocations.txt"
exit $code
