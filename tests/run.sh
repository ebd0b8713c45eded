#!/usr/bin/env bash
# The test command (README.md, .ci/run): prepares the Python interop peers in .venv, builds
# every binary, and runs every test. DDS tests create their own loopback-only network
# namespaces (unshare); nothing they start can reach the network.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! .venv/bin/python -c 'import cyclonedds, rosbags, mcap, mcap_ros2' 2>/dev/null; then
  echo "tests/run.sh: creating .venv with the interop peers (tests/interop/requirements.txt)" >&2
  python3 -m venv .venv
  .venv/bin/pip install --quiet --upgrade pip
  .venv/bin/pip install --quiet -r tests/interop/requirements.txt
fi
export SHEPHERD_PYTHON="$PWD/.venv/bin/python"
cargo build --release --workspace
cargo test --release --workspace "$@"
