#!/bin/bash
# Instructions per env step of a lookout-worker build, counted by callgrind: the totals of a
# 2 s and a 6 s `bench` run, differenced so that start-up cancels (64 envs, one thread).
#   docs/tools/instructions_per_step.sh target/release/lookout-worker pattern_base game
set -euo pipefail
bin=$1; env=$2; profile=$3
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
count() {
  valgrind --tool=callgrind --callgrind-out-file="$work/cg.out" "$bin" bench --env "$env" --envs 64 \
    --seconds "$1" --threads 1 --profile "$profile" --json > "$work/bench.json" 2>/dev/null
  steps=$(tail -n 1 "$work/bench.json" | python3 -c "import json, sys; print(json.load(sys.stdin)['env_steps'])")
  total=$(callgrind_annotate "$work/cg.out" | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
  echo "$steps $total"
}
read -r short_steps short_total < <(count 2)
read -r long_steps long_total < <(count 6)
python3 -c "print(f'$env ($profile): {($long_total - $short_total) / ($long_steps - $short_steps):.0f} instructions per env step ({$short_steps} and {$long_steps} steps)')"
