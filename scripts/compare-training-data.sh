#!/usr/bin/env bash
# Issue #27's comparison: does training on the calibrated-and-randomised data shrink the
# sim-to-real gap? The same LCCNet stage (the reference recipe's stage 1, scripts/train-reference.sh:
# 20 deg / 1.5 m, 40 epochs of the 1536 training frames, batch 8, seed 7) is trained on the
# default preset's data and on the `kitti` preset's, domain-randomised per frame. Each is judged
# through the validator on held-out sim scenes of its own flavour (canyon 5001, suburban 5002:
# presets and seeds no training used) and on the same real KITTI frames, from 20 deg / 1.5 m,
# uniform per axis, TRIALS (8) trials per frame. Then scripts/sim-to-real-ratio.py gives each arm's
# real / sim median ratio with a bootstrap CI, and the difference of the two.
#
#   scripts/compare-training-data.sh [WORK_DIR] [REF_DIR] [KITTI_DIR]
#       defaults: out/cmp27, out/ref (the reference training's folder), ../shared/data/kitti-object
#   EPOCHS=N   both arms' budget in epochs (40 by default, the reference's stage 1). With
#              another budget give a REF_DIR of its own, not the reference's: its stage 1 would
#              be trained, or resumed, to N epochs.
#   TRIALS=N   trials per frame in the sweeps (8 by default).
#
# REF_DIR is the calibrated arm as scripts/train-reference.sh makes it: its data and
# train/lccnet/stage1.pt are used, and trained there first when missing. The default arm is
# generated and trained in WORK_DIR. Every step resumes after a kill (the same command again).
# Expected wall time on 2 idle cores: about 10 min of data and 70 min of training per arm that
# is not trained yet, and 10 min of sweeps. Point KITTI_DIR at more real frames than the three
# shared ones for a narrower interval.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
work="$(realpath -m "${1:-$root/out/cmp27}")"
ref="$(realpath -m "${2:-$root/out/ref}")"
kitti="$(realpath -m "${3:-$root/../shared/data/kitti-object}")"
bin="${CALIBENCH:-$root/build/bin/calibench}"
[ -d "$kitti" ] || { echo "$0: no real KITTI folder at $kitti" >&2; exit 2; }

epochs="${EPOCHS:-40}"
trials="${TRIALS:-8}"

echo "[calibrated arm] $ref ($epochs epochs)"
CALIBENCH="$bin" STAGE1_EPOCHS="$epochs" "$root/scripts/train-reference.sh" "$ref" lccnet-stage1
echo "[default arm] $work ($epochs epochs)"
CALIBENCH="$bin" STAGE1_EPOCHS="$epochs" TRAINING_DATA=default \
  "$root/scripts/train-reference.sh" "$work" lccnet-stage1

for arm in default kitti; do
  dir="$work"
  [ "$arm" = kitti ] && dir="$ref"
  spec="$work/sweep-$arm.yaml"
  cat > "$spec.tmp" <<EOF
# Written by scripts/compare-training-data.sh: the $arm arm of issue #27's comparison.
seed: 2027
trials_per_frame: $trials
protocols: [uniform]
ranges: [20deg/1.5m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - {label: sim-canyon-5001, domain: sim, path: $dir/data/heldout-canyon-5001}
  - {label: sim-suburban-5002, domain: sim, path: $dir/data/heldout-suburban-5002}
  - {label: kitti, domain: real, path: $kitti}
methods:
  - identity
  - {name: lccnet, label: lccnet-$arm, settings: {weights: $dir/train/lccnet/stage1.pt, device: cpu, threads: 2}}
EOF
  mv "$spec.tmp" "$spec"
  echo "[sweep] $arm"
  "$bin" sweep "$spec" --out "$work/sweep-$arm" --threads 1
done
# By trial, then by frame (the honest interval when there are few real frames).
for by in "" --by-frame; do
  python3 "$root/scripts/sim-to-real-ratio.py" $by "$work/sweep-default:lccnet-default" \
    "$work/sweep-kitti:lccnet-kitti"
done | tee "$work/ratio.txt.tmp"
mv "$work/ratio.txt.tmp" "$work/ratio.txt"
echo "[done] $work/ratio.txt"
