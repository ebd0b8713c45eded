#!/usr/bin/env bash
# Figures of the flight-stack bridges, each against its independent peer (tests/interop/
# flight_peers.py: Cyclone DDS as PX4, pymavlink as ArduPilot), free-running on the wall
# clock: setpoint-to-wire latency (planner setpoint written -> the bridge's setpoint on the
# stack's side), the spacing of the bridge's stream (PX4: offboard_control_mode; MAVLink:
# its HEARTBEAT), and the bridge's CPU (user + system time over the run, % of one core).
# Writes docs/flight_stacks/bench.json and prints a table.
#   docs/flight_stacks/bench.sh [RUNS]
# Runs DDS nodes: call it inside a private network namespace (../shared/netns-run).
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-3}
py=.venv/bin/python
tmp=$(mktemp -d)
hz=$(getconf CLK_TCK)
for bridge in px4_bridge mavlink_bridge; do
  peer=${bridge%_bridge}
  for k in $(seq "$runs"); do
    target/release/$bridge --ros-args -p supervisor.hold_s:=1.0 -p supervisor.takeoff_altitude:=1.6 2> "$tmp/$bridge-$k.log" &
    b=$!
    sleep 0.5
    t0=$(date +%s.%N); c0=$(awk '{print $14 + $15}' /proc/$b/stat)
    PYTHONPATH=tests/interop $py tests/interop/flight_peers.py "$peer" --seconds 40 > "$tmp/$bridge-$k.json" || true
    t1=$(date +%s.%N); c1=$(awk '{print $14 + $15}' /proc/$b/stat)
    kill -INT $b; wait $b || true
    echo "$c0 $c1 $t0 $t1 $hz" > "$tmp/$bridge-$k.cpu"
  done
done
$py - "$tmp" "$runs" "$(nproc)" <<'PY'
import json, pathlib, statistics, sys
tmp, runs, cores = pathlib.Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
out = {"cores": cores, "runs": runs}
print(f"| bridge | setpoint-to-wire latency p50 / p99, ms | stream spacing p50 / p99, ms | CPU, % of one core | runs |")
print("|---|---|---|---|---|")
for bridge, gap_key in [("px4_bridge", "stream_gap_ms"), ("mavlink_bridge", "heartbeat_gap_ms")]:
    reps = [json.loads((tmp / f"{bridge}-{k}.json").read_text()) for k in range(1, runs + 1)]
    def cpu_percent(k):
        c0, c1, t0, t1, hz = map(float, (tmp / f"{bridge}-{k}.cpu").read_text().split())
        return (c1 - c0) / hz / (t1 - t0) * 100.0
    cpu = [cpu_percent(k) for k in range(1, runs + 1)]
    errors = [e for r in reps for e in r["errors"]]
    lat = [r["latency_ms"] for r in reps]
    gap = [r[gap_key] for r in reps]
    med = lambda xs, k: statistics.median(x[k] for x in xs)
    out[bridge] = {"latency_ms": lat, gap_key: gap, "cpu_percent": cpu, "errors": errors}
    print(f"| {bridge} | {med(lat, 'p50'):.2f} / {med(lat, 'p99'):.2f} | {med(gap, 'p50'):.1f} / {med(gap, 'p99'):.1f} | {statistics.median(cpu):.1f} | {runs} (medians){' ERRORS' if errors else ''} |")
pathlib.Path("docs/flight_stacks/bench.json").write_text(json.dumps(out, indent=1) + "\n")
PY
