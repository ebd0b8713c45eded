#!/usr/bin/env bash
# Ablation: the emulated PX4's take-off spool-up (COM_SPOOLUP_TIME) and ramp (MPC_TKO_RAMP_T)
# against the action delay. Plays sim_px4.yaml on seeds 11..15 twice, as it is and with
# px4.spoolup_s and px4.takeoff_ramp_s at 0 (nothing else changed), records both, and prints
# the mean cruise phase by decision distance and the refitted predictor of each.
#   docs/flight_stacks/ablate-takeoff.sh [OUT_DIR]     (default: a temporary directory)
# Environment: BIN=DIR as in compare.sh. Runs DDS nodes: call it inside a private network
# namespace (../shared/netns-run).
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${BIN:-target/release}
out=${1:-$(mktemp -d)}
mkdir -p "$out"
cp launch_configs/params/px4.yaml "$out/px4-noramp.yaml"
cat >> "$out/px4-noramp.yaml" <<'YAML'
    px4:
      spoolup_s: 0.0
      takeoff_ramp_s: 0.0
YAML
for seed in 11 12 13 14 15; do
  for v in normal noramp; do
    mkdir -p "$out/$v/$seed"
    extra=()
    [ "$v" = noramp ] && extra=(--arg "plant_params:=$out/px4-noramp.yaml")
    "$bin/shepherd" launch launch_configs/sim_px4.yaml --arg "seed:=$seed" --json --quiet-nodes --timeout 600 --bag-dir "$out/$v/$seed" "${extra[@]}" > "$out/$v/$seed.json"
  done
done
for v in normal noramp; do
  echo "== $v"
  "$bin/shepherd" delay fit --bags "$out/$v"/1*/*/ --check-bags "$out/$v"/1*/*/ --out "$out/$v.json" --flights-out "$out/$v-flights.json" 2>&1 | grep -E "wrote"
  python3 - "$out/$v-flights.json" <<'PY'
import json, math, statistics, sys
f = json.load(open(sys.argv[1]))
for lo, hi in [(0, 1.5), (1.5, 3), (3, 6), (6, 1e9)]:
    xs = [s["phases"][0] for s in f if lo <= s["distance"] < hi]
    if len(xs) > 1:
        print(f"  distance {lo}-{hi} m: {len(xs)} flights, cruise {statistics.mean(xs):.2f} ± {1.96 * statistics.stdev(xs) / math.sqrt(len(xs)):.2f} s")
print(f"  {len(f)} flights, mean delay {statistics.mean(s['delay'] for s in f):.2f} s")
PY
done
