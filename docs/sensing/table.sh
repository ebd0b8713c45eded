#!/usr/bin/env bash
# Issue 20's table: oracle vs camera sensing, point vs quadrotor, paper-lut and rollout (our
# best policy), on the iarc preset, seeds FIRST..LAST (default 1..100), in process (`shepherd
# sim`, closed loop: the node set's steppers, as over DDS in lockstep). Writes
# docs/sensing/table.json (per configuration and seed: herded, d_sum, lost, collisions, the
# tracker's metrics) and prints the table with means and 95 % intervals, and the paired
# differences (same seeds) camera - oracle.
#   docs/sensing/table.sh [FIRST LAST]
# Environment: BIN=DIR (default target/release), OUT=FILE (default docs/sensing/table.json),
# PRESETS="iarc paper" (default iarc).
set -euo pipefail
cd "$(dirname "$0")/../.."
first=${1:-1}
last=${2:-100}
bin=${BIN:-target/release}
out=${OUT:-docs/sensing/table.json}
presets=${PRESETS:-iarc}
tmp=$(mktemp -d)
for preset in $presets; do
  for sensor in oracle camera; do
    for vehicle in point quadrotor; do
      for policy in paper-lut rollout; do
        "$bin/shepherd" -q sim --preset "$preset" --sensor "$sensor" --vehicle "$vehicle" --policy "$policy" \
          --seed "$first" --episodes $((last - first + 1)) --json > "$tmp/$preset-$sensor-$vehicle-$policy.json"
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
def pooled(ts):
    gt = sum(t["ground_truth"] for t in ts)
    bad = sum(t["misses"] + t["false_positives"] + t["id_switches"] for t in ts)
    den = sum(t["ground_truth"] + t["matches"] + t["false_positives"] for t in ts)
    idtp2 = sum(t["idf1"] * (t["ground_truth"] + t["matches"] + t["false_positives"]) for t in ts)
    m = sum(t["matches"] for t in ts)
    sq = sum(t["position_rmse_m"] ** 2 * t["matches"] for t in ts)
    return (1 - bad / gt if gt else 0.0, idtp2 / den if den else 0.0, sum(t["id_switches"] for t in ts) / len(ts), math.sqrt(sq / m) if m else 0.0)
rows = {}
for f in sorted(tmp.glob("*.json")):
    r = json.loads(f.read_text())
    eps = r["episodes"]
    rows[f.stem] = {
        "preset": r["preset"], "sensor": r["sensor"], "vehicle": r["vehicle"], "policy": r["policy"],
        "seeds": [e["seed"] for e in eps],
        "herded": [e["herded"] for e in eps],
        "d_sum": [e["driven_distance_m"] for e in eps],
        "lost": [e["lost"] for e in eps],
        "collisions": [e["collisions"] for e in eps],
        "tracking": [e["tracking"] for e in eps],
    }
pathlib.Path(out).write_text(json.dumps(rows, indent=0) + "\n")
order = sorted(rows.values(), key=lambda r: (r["preset"], r["policy"], r["sensor"] != "oracle", r["vehicle"] != "point"))
print("| preset | policy | sensor | vehicle | herded | d_sum, m | lost | collisions (total) | MOTA | IDF1 | id switches per game | position RMSE, m |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for r in order:
    h, hh = ci(r["herded"]); d, dh = ci(r["d_sum"]); l, lh = ci(r["lost"])
    mota, idf1, sw, rmse = pooled(r["tracking"])
    print(f"| {r['preset']} | {r['policy']} | {r['sensor']} | {r['vehicle']} | {h:.2f} ± {hh:.2f} | {d:.1f} ± {dh:.1f} | {l:.2f} ± {lh:.2f} | {sum(r['collisions'])} | {mota:.3f} | {idf1:.3f} | {sw:.1f} | {rmse:.3f} |")
print()
print("| preset | policy | vehicle | camera - oracle, herded (paired by seed) | d_sum, m |")
print("|---|---|---|---|---|")
for r in order:
    if r["sensor"] != "camera":
        continue
    o = next(x for x in order if x["sensor"] == "oracle" and (x["preset"], x["policy"], x["vehicle"]) == (r["preset"], r["policy"], r["vehicle"]))
    assert o["seeds"] == r["seeds"]
    dh = ci([a - b for a, b in zip(r["herded"], o["herded"])]); dd = ci([a - b for a, b in zip(r["d_sum"], o["d_sum"])])
    print(f"| {r['preset']} | {r['policy']} | {r['vehicle']} | {dh[0]:+.2f} ± {dh[1]:.2f} | {dd[0]:+.1f} ± {dd[1]:.1f} |")
PY
rm -rf "$tmp"
