#!/usr/bin/env bash
# Eq. 25's coverage of the predictor refitted per vehicle model and cruise: `shepherd delay
# fit` with N fitting flights and N fresh ones (default 1000; every action, the delay-fit
# scenarios' own seeds, not the scoring seeds), both presets. Prints each fit's report line.
#   docs/vehicles/coverage.sh [N]
set -euo pipefail
cd "$(dirname "$0")/../.."
n=${1:-1000}
bin=${BIN:-target/release}
for preset in paper iarc; do
  for vehicle in point quadrotor; do
    for cruise in field mppi; do
      echo "== $preset $vehicle $cruise"
      "$bin/shepherd" delay fit --preset "$preset" --vehicle "$vehicle" --cruise "$cruise" --flights "$n" --out "$(mktemp)" 2>&1 | grep -E "wrote|covers"
    done
  done
done
