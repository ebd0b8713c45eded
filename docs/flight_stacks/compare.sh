#!/usr/bin/env bash
# Scores of full 600 s games through each flight-stack interface, side by side with the
# direct plant (sim.yaml) and the in-process simulator, for the same seeds (default 1..10),
# rollout policy, paper preset, lockstep. Writes docs/flight_stacks/scores.json and prints a
# table with means and 95 % intervals.
#   docs/flight_stacks/compare.sh [FIRST_SEED] [LAST_SEED]
# Runs DDS nodes: call it inside a private network namespace (../shared/netns-run).
set -euo pipefail
cd "$(dirname "$0")/../.."
first=${1:-1}
last=${2:-10}
out=docs/flight_stacks/scores.json
tmp=$(mktemp -d)
target/release/shepherd sim --episodes $((last - first + 1)) --seed "$first" --json > "$tmp/inprocess.json"
for cfg in sim sim_px4 sim_mavlink; do
  for seed in $(seq "$first" "$last"); do
    target/release/shepherd launch "launch_configs/$cfg.yaml" --arg "seed:=$seed" --json --no-record --quiet-nodes --timeout 600 > "$tmp/$cfg-$seed.json"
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
def ci(xs):
    m = statistics.mean(xs)
    h = 2.262 * statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else 0.0  # t(0.975, 9)
    return m, h
result = {"seeds": seeds, "herded": rows, "driven_distance": dist}
pathlib.Path(out).write_text(json.dumps(result, indent=1) + "\n")
print("| run | herded per seed " + " ".join(str(s) for s in seeds) + " | herded mean (95 % CI) | d_sum mean (95 % CI), m |")
print("|---|---|---|---|")
for k in rows:
    m, h = ci(rows[k]); dm, dh = ci(dist[k])
    print(f"| {k} | {' '.join(str(x) for x in rows[k])} | {m:.1f} ± {h:.1f} | {dm:.1f} ± {dh:.1f} |")
PY
