#!/usr/bin/env bash
# Scores of full 600 s games through each flight-stack interface, side by side with the
# direct plant (sim.yaml) and the in-process simulator, for the same seeds (default 1..10),
# rollout policy, paper preset, lockstep. Writes docs/flight_stacks/scores.json and prints a
# table with means and 95 % intervals.
#   docs/flight_stacks/compare.sh [FIRST_SEED] [LAST_SEED]
# Environment:
#   BIN=DIR        the shepherd binary and the nodes beside it (default target/release; a copy
#                  keeps a long run safe from a rebuild)
#   OUT=FILE       where the JSON goes (default docs/flight_stacks/scores.json)
#   DELAY_DIR=DIR  the decider of CFG.yaml gets DIR/CFG.json as its delay predictor where it
#                  exists (refitted per stack: docs/flight_stacks/refit.sh)
#   BAG_DIR=DIR    record each game there (default: no recording)
# Runs DDS nodes: call it inside a private network namespace (../shared/netns-run).
set -euo pipefail
cd "$(dirname "$0")/../.."
first=${1:-1}
last=${2:-10}
bin=${BIN:-target/release}
out=${OUT:-docs/flight_stacks/scores.json}
tmp=$(mktemp -d)
"$bin/shepherd" sim --episodes $((last - first + 1)) --seed "$first" --json > "$tmp/inprocess.json"
for cfg in sim sim_px4 sim_mavlink; do
  extra=()
  if [ -n "${DELAY_DIR:-}" ] && [ -f "$DELAY_DIR/$cfg.json" ]; then
    extra+=(--arg "delay_file:=$(realpath "$DELAY_DIR/$cfg.json")")
  fi
  if [ -n "${BAG_DIR:-}" ]; then
    mkdir -p "$BAG_DIR/$cfg"
    extra+=(--bag-dir "$BAG_DIR/$cfg")
  else
    extra+=(--no-record)
  fi
  for seed in $(seq "$first" "$last"); do
    "$bin/shepherd" launch "launch_configs/$cfg.yaml" --arg "seed:=$seed" --json --quiet-nodes --timeout 600 "${extra[@]}" > "$tmp/$cfg-$seed.json"
  done
done
python3 - "$tmp" "$first" "$last" "$out" <<'PY'
import json, math, pathlib, statistics, sys
tmp, first, last, out = pathlib.Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
seeds = list(range(first, last + 1))
inproc = json.loads((tmp / "inprocess.json").read_text())
eps = inproc["episodes"]
rows = {"in-process (shepherd sim)": [e["herded"] for e in eps]}
dist = {"in-process (shepherd sim)": [e["driven_distance_m"] for e in eps]}
for cfg in ["sim", "sim_px4", "sim_mavlink"]:
    games = [json.loads((tmp / f"{cfg}-{s}.json").read_text()) for s in seeds]
    rows[f"{cfg}.yaml"] = [g["herded"] for g in games]
    dist[f"{cfg}.yaml"] = [g["driven_distance_m"] for g in games]
# Student's t at 0.975 for n - 1 degrees of freedom (tables), the normal value beyond 30.
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
        11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120, 17: 2.110, 18: 2.101, 19: 2.093, 20: 2.086,
        21: 2.080, 22: 2.074, 23: 2.069, 24: 2.064, 25: 2.060, 26: 2.056, 27: 2.052, 28: 2.048, 29: 2.045, 30: 2.042}
def ci(xs):
    m = statistics.mean(xs)
    h = T975.get(len(xs) - 1, 1.960) * statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else 0.0
    return m, h
result = {"seeds": seeds, "herded": rows, "driven_distance": dist}
pathlib.Path(out).write_text(json.dumps(result, indent=1) + "\n")
print("| run | herded per seed " + " ".join(str(s) for s in seeds) + " | herded mean (95 % CI) | d_sum mean (95 % CI), m |")
print("|---|---|---|---|")
for k in rows:
    m, h = ci(rows[k]); dm, dh = ci(dist[k])
    print(f"| {k} | {' '.join(str(x) for x in rows[k])} | {m:.1f} ± {h:.1f} | {dm:.1f} ± {dh:.1f} |")
PY
