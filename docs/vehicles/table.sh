#!/usr/bin/env bash
# Issue 19's table: point vs quadrotor, field vs MPPI cruise, both presets, paper-lut and
# rollout (our best policy), seeds FIRST..LAST (default 1..100), in process (`shepherd sim`,
# closed loop: the node set's steppers, as over DDS in lockstep). Writes
# docs/vehicles/table.json (per configuration and seed: herded, d_sum, lost, collisions,
# minimum obstacle clearance) and prints the table with means and 95 % intervals, and the
# paired differences (same seeds) quadrotor - point and mppi - field.
#   docs/vehicles/table.sh [FIRST LAST]
# Environment: BIN=DIR (default target/release), OUT=FILE (default docs/vehicles/table.json).
set -euo pipefail
cd "$(dirname "$0")/../.."
first=${1:-1}
last=${2:-100}
bin=${BIN:-target/release}
out=${OUT:-docs/vehicles/table.json}
tmp=$(mktemp -d)
for preset in paper iarc; do
  for vehicle in point quadrotor; do
    for cruise in field mppi; do
      for policy in paper-lut rollout; do
        "$bin/shepherd" -q sim --preset "$preset" --vehicle "$vehicle" --cruise "$cruise" --policy "$policy" \
          --seed "$first" --episodes $((last - first + 1)) --json > "$tmp/$preset-$vehicle-$cruise-$policy.json"
      done
    done
  done
done
python3 - "$tmp" "$out" <<'PY'
import json, math, pathlib, statistics, sys
tmp, out = pathlib.Path(sys.argv[1]), sys.argv[2]
def ci(xs):
    m = statistics.mean(xs)
    return m, (1.96 * statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else 0.0)
rows = {}
for f in sorted(tmp.glob("*.json")):
    r = json.loads(f.read_text())
    eps = r["episodes"]
    rows[f.stem] = {
        "preset": r["preset"], "vehicle": r["vehicle"], "cruise": r["cruise"], "policy": r["policy"],
        "seeds": [e["seed"] for e in eps],
        "herded": [e["herded"] for e in eps],
        "d_sum": [e["driven_distance_m"] for e in eps],
        "lost": [e["lost"] for e in eps],
        "collisions": [e["collisions"] for e in eps],
        "min_clearance": [e.get("min_obstacle_clearance_m") for e in eps],
    }
pathlib.Path(out).write_text(json.dumps(rows, indent=0) + "\n")
print("| preset | policy | vehicle | cruise | herded | d_sum, m | lost | collisions (total) | min obstacle clearance, m: mean of games / lowest |")
print("|---|---|---|---|---|---|---|---|---|")
for k, r in rows.items():
    h, hh = ci(r["herded"]); d, dh = ci(r["d_sum"]); l, lh = ci(r["lost"])
    cl = [c for c in r["min_clearance"] if c is not None]
    clear = f"{statistics.mean(cl):.2f} ± {1.96 * statistics.stdev(cl) / math.sqrt(len(cl)):.2f} / {min(cl):.2f}" if len(cl) > 1 else "(no obstacle robots)"
    print(f"| {r['preset']} | {r['policy']} | {r['vehicle']} | {r['cruise']} | {h:.2f} ± {hh:.2f} | {d:.1f} ± {dh:.1f} | {l:.2f} ± {lh:.2f} | {sum(r['collisions'])} | {clear} |")
print()
print("| preset | policy | change (paired by seed) | herded | d_sum, m |")
print("|---|---|---|---|---|")
for preset in ["paper", "iarc"]:
    for policy in ["paper-lut", "rollout"]:
        for a, b, label in [(("quadrotor", "field"), ("point", "field"), "quadrotor - point (field)"), (("quadrotor", "mppi"), ("point", "mppi"), "quadrotor - point (mppi)"),
                            (("point", "mppi"), ("point", "field"), "mppi - field (point)"), (("quadrotor", "mppi"), ("quadrotor", "field"), "mppi - field (quadrotor)")]:
            ra, rb = rows[f"{preset}-{a[0]}-{a[1]}-{policy}"], rows[f"{preset}-{b[0]}-{b[1]}-{policy}"]
            assert ra["seeds"] == rb["seeds"]
            dh = ci([x - y for x, y in zip(ra["herded"], rb["herded"])]); dd = ci([x - y for x, y in zip(ra["d_sum"], rb["d_sum"])])
            print(f"| {preset} | {policy} | {label} | {dh[0]:+.2f} ± {dh[1]:.2f} | {dd[0]:+.1f} ± {dd[1]:.1f} |")
PY
