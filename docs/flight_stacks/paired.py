#!/usr/bin/env python3
"""Paired differences, per seed, between the runs of compare.sh JSON files: each bridge
against the direct plant (sim.yaml) of the same file, and each run of one file against the
same run of another (same seeds). Means with 95 % t intervals.
  docs/flight_stacks/paired.py scores-before.json scores.json scores-refit.json
"""
import json, math, statistics, sys

T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
        11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120, 17: 2.110, 18: 2.101, 19: 2.093, 20: 2.086}

def ci(d):
    m = statistics.mean(d)
    h = T975.get(len(d) - 1, 1.960) * statistics.stdev(d) / math.sqrt(len(d)) if len(d) > 1 else 0.0
    return f"{m:+.2f} ± {h:.2f}"

files = sys.argv[1:]
runs = [json.load(open(f)) for f in files]
print("| file | run | herded minus sim.yaml's, paired | d_sum minus sim.yaml's, m, paired |")
print("|---|---|---|---|")
for f, r in zip(files, runs):
    base_h, base_d = r["herded"]["sim.yaml"], r["driven_distance"]["sim.yaml"]
    for k in ["sim_px4.yaml", "sim_mavlink.yaml"]:
        print(f"| {f} | {k} | {ci([a - b for a, b in zip(r['herded'][k], base_h)])} | {ci([a - b for a, b in zip(r['driven_distance'][k], base_d)])} |")
print()
print("| run | " + " | ".join(f"{files[i]} minus {files[0]}" for i in range(1, len(files))) + " |")
print("|---|" + "---|" * (len(files) - 1))
for k in runs[0]["herded"]:
    if all(k in r["herded"] and r["seeds"] == runs[0]["seeds"] for r in runs):
        print(f"| {k} | " + " | ".join(ci([a - b for a, b in zip(r['herded'][k], runs[0]['herded'][k])]) for r in runs[1:]) + " |")
