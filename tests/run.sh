#!/usr/bin/env bash
# The test command (README.md, .ci/run): prepares the Python interop peers in .venv and the
# Fast DDS one (apt packages, then a C++ build), builds every binary, runs every test, and
# checks that no process it started is left. DDS tests
# create their own loopback-only network (and process-ID) namespaces with unshare; nothing
# they start can reach the network or outlive its test.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! .venv/bin/python -c 'import cyclonedds, rosbags, mcap, mcap_ros2, pymavlink, rotorpy, stonesoup, motmetrics' 2>/dev/null; then
  echo "tests/run.sh: creating .venv with the interop peers (tests/interop/requirements.txt)" >&2
  [ -x .venv/bin/pip ] || python3 -m venv .venv
  .venv/bin/pip install --quiet --upgrade pip
  .venv/bin/pip install --quiet -r tests/interop/requirements.txt
fi
# The Fast DDS peer (tests/interop/fastdds) builds against Debian's eProsima Fast DDS; the
# link tests (tests/link.rs) drop packets with nftables.
fastdds_pkgs="libfastrtps-dev fastddsgen g++ nftables"
if ! dpkg -s $fastdds_pkgs >/dev/null 2>&1; then
  echo "tests/run.sh: installing the Fast DDS interop peer's packages ($fastdds_pkgs)" >&2
  sudo=""; [ "$(id -u)" = 0 ] || sudo="sudo"
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q $fastdds_pkgs >/dev/null \
    || { $sudo apt-get update -q >/dev/null && $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q $fastdds_pkgs >/dev/null; }
fi
tests/interop/fastdds/build.sh target/fastdds >/dev/null
# Every crate `cargo metadata` resolves for this host (tests/layering.rs reads it offline),
# some of which a build alone never downloads. Without a network (a re-run in a namespace)
# the registry cache from an earlier run has to do.
cargo fetch --quiet || echo "tests/run.sh: cargo fetch failed (no network?); using the local registry cache" >&2
export SHEPHERD_PYTHON="$PWD/.venv/bin/python"
cargo build --release --workspace
status=0
cargo test --release --workspace "$@" || status=$?
bins="$PWD/target/(release/(sim_plant|sim_sensor|arena_estimator|decider|trajectory_planner|bag_recorder|px4_bridge|mavlink_bridge|shepherd)|fastdds/fastdds_peer)( |$)"
if left=$(pgrep -a -f "$bins"); then
  echo "tests/run.sh: the tests left processes running:" >&2
  echo "$left" >&2
  status=1
fi
exit $status
