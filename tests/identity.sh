#!/usr/bin/env bash
# Behaviour fingerprint for refactors (issue 23: "in-process results bit-identical to main
# before the change"). Prints one line per case: the SHA-256 of its episodes as
# `shepherd sim --json` (or `shepherd launch --json`) prints them, timing left out, so two
# lines are equal exactly when every score, distance and final robot state is equal bit for
# bit (serde_json prints each f64 so that it reads back to the same bits).
#   in process: preset {paper, iarc} x policy {paper-lut, rollout, dqn, idle} x execution
#               {closed-loop, ideal}, seeds 1..20 each;
#   through each bridge: sim_px4.yaml and sim_mavlink.yaml in lockstep (their default),
#               seeds 1..5, 90 s games (needs unshare: run it under ../shared/netns-run).
# Usage: tests/identity.sh [--no-bridges] > fingerprint.txt; diff it against the same run on
# the commit before the change (the LUTs and predictors are built into a fresh cache, so
# nothing cached by another build is reused). Takes ~15 min on 2 cores; not part of CI.
set -euo pipefail
cd "$(dirname "$0")/.."
bridges=1
[ "${1:-}" = "--no-bridges" ] && bridges=0
cargo build --release --workspace -q
S="$PWD/target/release/shepherd"
export SHEPHERD_CACHE_DIR="${SHEPHERD_CACHE_DIR:-$(mktemp -d)}"
D=docs/reproduction
canon='import json,sys,hashlib
d=json.load(sys.stdin)
eps=d["episodes"] if "episodes" in d else d.get("games",[d])
for e in eps:
    for k in ("wall_s","times_real_time","timing","peak_rss_kib"): e.pop(k,None)
print(hashlib.sha256(json.dumps(eps,sort_keys=True).encode()).hexdigest())'
for preset in paper iarc; do
  for policy in paper-lut rollout dqn idle; do
    for execution in closed-loop ideal; do
      extra=()
      [ "$policy" = dqn ] && extra=(--dqn "$D/dqn-$preset.safetensors")
      h=$("$S" -q sim --preset "$preset" --policy "$policy" --execution "$execution" --seed 1 --episodes 20 --json "${extra[@]}" | python3 -c "$canon")
      echo "sim $preset $policy $execution seeds 1..20 $h"
    done
  done
done
if [ "$bridges" = 1 ]; then
  for cfg in sim_px4 sim_mavlink; do
    for seed in 1 2 3 4 5; do
      h=$("$S" launch "launch_configs/$cfg.yaml" --arg "seed:=$seed" --set arena.duration=90 --json --no-record 2>/dev/null | python3 -c "$canon")
      echo "launch $cfg lockstep seed $seed 90s $h"
    done
  done
fi
