#!/usr/bin/env bash
# Instructions an in-process episode costs, and how they split between the cores and the
# rest (messages, their checks and conversions, the wiring). Counted by callgrind, so the
# figures are the same on every run and on a busy machine, unlike wall time.
# Usage: docs/reproduction/instructions.sh [SHEPHERD] [PRESET] [POLICY] [EPISODES]
#   SHEPHERD: the binary (default target/release/shepherd; a `git worktree` build of an
#   older commit to compare). Needs valgrind (apt-get install valgrind). Seeds 1..EPISODES
#   (default 2), one thread. Prints per episode: all of run_episode, each core entry point
#   (inclusive: what it calls counts), their sum, and the rest.
set -euo pipefail
S="${1:-target/release/shepherd}"
preset="${2:-paper}"
policy="${3:-paper-lut}"
n="${4:-2}"
out="$(mktemp)"
trap 'rm -f "$out"' EXIT
RAYON_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file="$out" "$S" sim --preset "$preset" --policy "$policy" --episodes "$n" --seed 1 -q >/dev/null 2>&1
callgrind_annotate --inclusive=yes --threshold=100 "$out" 2>/dev/null | python3 -c '
import re, sys
n = int(sys.argv[1])
# The cores, each entered from the in-process loop (none of them calls another).
cores = ["sim_plant::world::World::step", "sim_plant::sensor::Sensor::observe",
         "arena_estimator::ArenaEstimator::on_drone_state", "arena_estimator::ArenaEstimator::estimate",
         "arena_estimator::ArenaEstimator::on_robot_detection", "arena_estimator::ArenaEstimator::on_obstacle_detection",
         "arena_estimator::ArenaEstimator::on_action_accomplished", "trajectory_planner::ThreePhasePlanner::tick",
         "trajectory_planner::ThreePhasePlanner::start", "policies::"]
total, found = None, {}
for line in sys.stdin:
    m = re.match(r"\s*([\d,]+) \([^)]*\)\s+\S*?:(.*?) \[", line)
    if not m:
        continue
    ir, name = int(m.group(1).replace(",", "")), m.group(2)
    if name.endswith("::run_episode") and total is None:
        total = ir
    for c in cores:
        if name == c or (c.endswith("::") and name.startswith(c) and "::decide" in name):
            found[name] = max(found.get(name, 0), ir)
core = sum(found.values())
print(f"per episode (mean of {n}), millions of instructions")
print(f"  run_episode            {total / n / 1e6:8.1f}")
for k, v in sorted(found.items(), key=lambda kv: -kv[1]):
    print(f"  {k:<55s} {v / n / 1e6:8.1f}")
print(f"  cores, together        {core / n / 1e6:8.1f}")
print(f"  the rest               {(total - core) / n / 1e6:8.1f}")
' "$n"
