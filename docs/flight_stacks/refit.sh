#!/usr/bin/env bash
# The action-delay predictor refitted through each flight-stack interface: records lockstep
# games of sim.yaml, sim_px4.yaml and sim_mavlink.yaml (paper preset, rollout policy, the
# in-process predictor) on the fitting seeds, fits the predictor on their accomplished actions
# (`shepherd delay fit --bags`: each action's hold for the due time taken out), and checks it
# on the check seeds' games beside the in-process predictor (`--against`). Writes
# docs/flight_stacks/refit/CFG.json (one predictor per interface) and refit/refit.txt.
#   docs/flight_stacks/refit.sh [FIT_FIRST FIT_LAST CHECK_FIRST CHECK_LAST]   (default 11 13 14 15)
# The scores with these predictors, on the scoring seeds:
#   DELAY_DIR=docs/flight_stacks/refit OUT=docs/flight_stacks/scores-refit.json docs/flight_stacks/compare.sh
# Environment: BIN=DIR as in compare.sh; BAGS=DIR keeps the recorded games (BAGS/CFG/SEED/...;
# a seed already recorded there is not played again; default: a temporary directory).
# Runs DDS nodes: call it inside a private network namespace (../shared/netns-run).
set -euo pipefail
cd "$(dirname "$0")/../.."
ff=${1:-11}
fl=${2:-13}
cf=${3:-14}
cl=${4:-15}
bin=${BIN:-target/release}
bags=${BAGS:-$(mktemp -d)}
out=docs/flight_stacks/refit
mkdir -p "$out"
: > "$out/refit.txt"
for cfg in sim sim_px4 sim_mavlink; do
  for seed in $(seq "$ff" "$cl"); do
    if ! ls "$bags/$cfg/$seed"/*/metadata.yaml > /dev/null 2>&1; then
      mkdir -p "$bags/$cfg/$seed"
      "$bin/shepherd" launch "launch_configs/$cfg.yaml" --arg "seed:=$seed" --json --quiet-nodes --timeout 600 --bag-dir "$bags/$cfg/$seed" > /dev/null
    fi
  done
done
# The in-process predictor the games were played with, as the decider's bag keeps it.
inproc=$(ls "$bags/sim/$ff"/*/assets/*delay-*.json | head -1)
for cfg in sim sim_px4 sim_mavlink; do
  fit=(); check=()
  for seed in $(seq "$ff" "$fl"); do fit+=("$bags/$cfg/$seed"/*/); done
  for seed in $(seq "$cf" "$cl"); do check+=("$bags/$cfg/$seed"/*/); done
  {
    echo "## $cfg.yaml: fitted on seeds $ff..$fl, checked on seeds $cf..$cl"
    "$bin/shepherd" delay fit --bags "${fit[@]}" --check-bags "${check[@]}" --against "$inproc" --out "$out/$cfg.json" 2>&1 | sed "s|$bags/||g"
    echo
  } | tee -a "$out/refit.txt"
done
