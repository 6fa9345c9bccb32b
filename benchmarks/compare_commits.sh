#!/usr/bin/env bash
# Before/after speed of a change: bench_core.py and a short Monte Carlo batch
# (bench_montecarlo.py) run alternately from worktrees of BASE and of HEAD (the last
# commit: commit first), ROUNDS times each, in the current environment. Results (JSON
# and logs) go to OUT (default benchmarks/results/compare_<base>_<head>), one file per
# tree and round.
#
#   bash benchmarks/compare_commits.sh BASE [ROUNDS] [OUT]
#
# Each tree runs its own copy of the scripts on its own package (PYTHONPATH), so the
# scripts may differ between the trees; the numbers compared are the same keys.
set -euo pipefail
base=${1:?usage: compare_commits.sh BASE [ROUNDS] [OUT]}
rounds=${2:-2}
here=$(cd "$(dirname "$0")/.." && pwd)
short=$(git -C "$here" rev-parse --short "$base")
head=$(git -C "$here" rev-parse --short HEAD)
out=${3:-$here/benchmarks/results/compare_${short}_$head}
mkdir -p "$out"
tmp=$(mktemp -d)
git -C "$here" worktree add --detach "$tmp/base" "$base" >/dev/null
git -C "$here" worktree add --detach "$tmp/head" "$head" >/dev/null
trap 'git -C "$here" worktree remove --force "$tmp/base"; git -C "$here" worktree remove --force "$tmp/head"' EXIT
{ echo "base $short, head $head, $(date -u +%FT%TZ)"; nproc; uptime
  grep -m1 "model name" /proc/cpuinfo || true; python -c "import jax; print('jax', jax.__version__)"
} > "$out/machine.txt"
for r in $(seq 1 "$rounds"); do
  for tree in base head; do
    dir=$tmp/$tree
    echo "round $r: $tree ($dir)"
    (cd "$dir" && PYTHONPATH="$dir" python benchmarks/bench_core.py --repeats 5 \
        --skip-autodiff-grad --out "$out/core_${tree}_$r.json" > "$out/core_${tree}_$r.log" 2>&1)
    (cd "$dir" && PYTHONPATH="$dir" python benchmarks/bench_montecarlo.py --horizon 20 \
        --sizes 4096 --precisions float32,float64 --repeats 3 --cpu-devices 2 \
        --skip single,numpy,ivp,flops --json "$out/mc_${tree}_$r.json" \
        > "$out/mc_${tree}_$r.log" 2>&1)
  done
done
echo "results in $out"
