#!/usr/bin/env bash
# Regenerate a robot's data set and models, and their prediction-error table, exactly as the
# shipped ones were made (models/README.md records the figures of both profiles).
#   scripts/train_models.sh diffdrive quick out/models_quick   # the fresh-clone check
#   scripts/train_models.sh diffdrive full models/diffdrive     # the shipped models
set -euo pipefail
cd "$(dirname "$0")/.."
robot=${1:?robot: diffdrive | quadrotor | msd}
profile=${2:-full}
out=${3:-models/$robot}
hold=(); hold_test=()
case "$robot" in
  diffdrive) n_train=2048; n_test=64; hold=(--action-hold 5); hold_test=(--action-hold 3)
             kinds="adnode_p1 adnode_p2 fixed_node mlp_p1 mlp_p2 cadm meta" ;;
  quadrotor) n_train=512; n_test=64; kinds="adnode_p1 adnode_p2 fixed_node mlp_p1 mlp_p2 cadm meta" ;;
  msd)       n_train=256; n_test=32; kinds="adnode_p1 adnode_p2 fixed_node" ;;
  *) echo "unknown robot $robot" >&2; exit 2 ;;
esac
adnode=.venv/bin/adnode
data=bags/train
[ -d "$data/${robot}_train" ] || $adnode collect "$robot" --out "$data/${robot}_train" \
  --trajectories "$n_train" --seed 0 "${hold[@]}"
[ -d "$data/${robot}_test" ] || $adnode collect "$robot" --out "$data/${robot}_test" \
  --trajectories "$n_test" --seed 1 --test-set "${hold_test[@]}"
# shellcheck disable=SC2086
$adnode train "$robot" --model $kinds --data "$data/${robot}_train" --out "$out" \
  --profile "$profile" --seed 0 --threads 1
$adnode eval model "$robot" --data "$data/${robot}_test" --models "$out" \
  --out "results/prediction/${robot}_${profile}" --threads 1
