#!/bin/bash
# Alternates an old build and this checkout's, round by round in one run (issue 22's cost
# measurement): per round and build, the Rust load generator against one worker of that build
# (`lookout-worker loadgen --envs 64 --seconds 5`), then `lookout bench --envs 8,64 --workers 1
# --ppo-iterations 0 --no-netns --no-rust-sim --seconds 3` with that build's learner and worker.
#   OLD_BIN      folder of the old release binaries (lookout-worker)
#   OLD_LEARNER  the old learner package folder, its lookout/_wire.abi3.so built from its proto
#   OUT          where the JSON goes (default out/alternate)   ROUNDS (default 3)
#   LOADGEN_S    seconds of each loadgen run (default 5)   BENCH=0 skips the lookout bench runs
# docs/tools/alternation_table.py summarises OUT: per-round ratios, their median and a paired interval.
set -u
cd "$(dirname "$0")/../.."
PY=$PWD/.venv/bin/python
OUT=${OUT:-out/alternate}
mkdir -p "$OUT"
for round in $(seq 1 "${ROUNDS:-3}"); do
  for build in old new; do
    if [ "$build" = old ]; then BIN=$OLD_BIN; PP=$OLD_LEARNER; else BIN=$PWD/target/release; PP=; fi
    ns=alternate-$build-$round-$$
    "$BIN/lookout-worker" --namespace "$ns" --id w0 --threads 2 --log-level warn > "$OUT/worker-$build-$round.log" 2>&1 &
    wpid=$!
    sleep 2
    "$BIN/lookout-worker" loadgen --namespace "$ns" --envs 64 --seconds "${LOADGEN_S:-5}" --json > "$OUT/loadgen-$build-$round.json"
    kill -TERM "$wpid"; wait "$wpid" 2>/dev/null
    [ "${BENCH:-1}" = 0 ] || PYTHONPATH=$PP LOOKOUT_WORKER=$BIN/lookout-worker "$PY" -c "from lookout.commands import cli; raise SystemExit(cli.main(['bench', '--envs', '8,64', '--workers', '1', '--ppo-iterations', '0', '--no-netns', '--no-rust-sim', '--seconds', '3', '--out', '$OUT/bench-$build-$round']))" > "$OUT/bench-$build-$round.log" 2>&1
    echo "round $round $build done $(date +%T) load $(cut -d' ' -f1 /proc/loadavg)"
  done
done
