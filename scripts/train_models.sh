#!/usr/bin/env bash
# Regenerate a robot's data set and models, and their prediction-error table, exactly as the
# shipped ones were made (models/README.md records the figures of both profiles).
#   scripts/train_models.sh diffdrive quick out/models_quick   # the fresh-clone check
#   scripts/train_models.sh diffdrive full models/diffdrive     # the shipped models
#   scripts/train_models.sh sphero full models/sphero           # the sim stand-in's Sphero models
set -euo pipefail
cd "$(dirname "$0")/.."
robot=${1:?robot: diffdrive | quadrotor | msd | sphero}
profile=${2:-full}
out=${3:-models/$robot}
hold=(); hold_test=(); topic=()
data=bags/train
test_bag=$data/${robot}_test
case "$robot" in
  diffdrive) n_train=2048; n_test=64; hold=(--action-hold 5); hold_test=(--action-hold 3)
             kinds="adnode_p1 adnode_p2 fixed_node mlp_p1 mlp_p2 cadm meta" ;;
  quadrotor) n_train=512; n_test=64; kinds="adnode_p1 adnode_p2 fixed_node mlp_p1 mlp_p2 cadm meta" ;;
  msd)       n_train=256; n_test=32; kinds="adnode_p1 adnode_p2 fixed_node" ;;
  # the Sphero stand-in: episodes of 100 steps per texture layout (bare table, all paper;
  # 40 x 100 = twice the paper's ~2000 pairs per texture: with 2000 the 10-step error was
  # 1.53x below constant velocity, with 4000 1.73x), states from the camera pipeline's
  # /robot/odom; the held-out test bag is shipped (bags/sphero_test)
  sphero)    n_train=40; n_test=3; kinds="adnode_p1 adnode_p2 fixed_node"
             topic=(--state-topic /robot/odom); test_bag=bags/sphero_test ;;
  *) echo "unknown robot $robot" >&2; exit 2 ;;
esac
adnode=.venv/bin/adnode
[ -d "$data/${robot}_train" ] || $adnode collect "$robot" --out "$data/${robot}_train" \
  --trajectories "$n_train" --seed 0 "${hold[@]}"
[ -d "$test_bag" ] || $adnode collect "$robot" --out "$test_bag" \
  --trajectories "$n_test" --seed 1 --test-set "${hold_test[@]}"
# shellcheck disable=SC2086
$adnode train "$robot" --model $kinds --data "$data/${robot}_train" --out "$out" \
  --profile "$profile" --seed 0 --threads 1 "${topic[@]}"
$adnode eval model "$robot" --data "$test_bag" --models "$out" \
  --out "results/prediction/${robot}_${profile}" --threads 1 "${topic[@]}"
