#!/usr/bin/env bash
# Regenerates every table, curve and plot of docs/reproduction.md from a clean build
# (2 cores: about 30 minutes). Seeds 1..100 for every reported figure; the DQN's learning
# curve is evaluated on the tuning games 901..905.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release -p shepherd
S=target/release/shepherd
D=docs/reproduction
# The DQN of Algorithm 1: the paper preset, and the iarc rules after and before the fixes.
$S -q dqn train --preset paper --steps 40000 --eval-every 2000 --out $D/dqn-paper.safetensors
$S -q dqn train --preset iarc --steps 40000 --eval-every 2000 --out $D/dqn-iarc.safetensors
$S -q dqn train --preset iarc --rules docs/rules/iarc-before-v2.2.yaml --steps 40000 --eval-every 2000 --out $D/dqn-iarc-before.safetensors
# The paper preset's readings, under both executions, and every policy.
$S -q repro readings --out $D --dqn $D/dqn-paper.safetensors
# The iarc preset before and after the firmware v2.2 fixes, every policy.
$S -q repro iarc --out $D --dqn $D/dqn-iarc.safetensors --dqn-before $D/dqn-iarc-before.safetensors
# The closed loop against ideal execution under the iarc rules (issue 17): each change added
# to the loop before and removed from the loop after, the predictor's plain quantiles.
$S -q repro gap --out $D
# Fig. 7(c): as the paper ran it (5 episodes per M, each table element sampled on its own),
# with 100 episodes per M, and with common random numbers.
$S -q lut sweep --execution ideal --sampling independent --episodes 5 --out $D/sweep-independent-5
$S -q lut sweep --execution ideal --sampling independent --episodes 100 --out $D/sweep-independent-100
$S -q lut sweep --execution ideal --sampling common --episodes 100 --out $D/sweep-common-100
# Trajectories like Fig. 7(a)(b) and Fig. 6(a)(b).
$S -q sim --policy paper-lut --execution ideal --episodes 1 --seed 1 --plot $D/pictures
$S -q sim --policy dqn --dqn $D/dqn-paper.safetensors --execution ideal --episodes 1 --seed 1 --plot $D/pictures
# Sec. VII-B: when the head touches take effect; Fig. 6(a)(b): consecutive actions on one target.
$S -q repro uturn --out $D --dqn $D/dqn-paper.safetensors
# Where the table stops being good enough: M below the paper's first value.
$S -q lut sweep --execution ideal --sampling independent --episodes 100 --from 1 --to 61 --step 6 --out $D/sweep-independent-small-m
# The iarc rules in ideal execution (section 6).
for P in paper-lut rollout idle; do
  $S -q sim --preset iarc --policy $P --execution ideal --episodes 100 --json > $D/iarc-ideal-$P.json
done
$S -q sim --preset iarc --policy dqn --dqn $D/dqn-iarc.safetensors --execution ideal --episodes 100 --json > $D/iarc-ideal-dqn.json
# The firmware's rules with one schedule for all robots (section 6).
for P in paper-lut rollout; do
  $S -q sim --preset iarc --set robots.timers=global --policy $P --episodes 100 --json > $D/iarc-global-timers-$P.json
done
