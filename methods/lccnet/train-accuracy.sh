#!/usr/bin/env bash
# The LCCNet `small` stage of methods/lccnet/README.md "Accuracy", command for command: four
# cosine cycles of one 20 deg / 1.5 m network, each from the previous cycle's weights and on
# more frames, validated every epoch on val-street-903 (never on the held-out sets 901 and 902
# that the validator judges it on). Data: methods/learning/make-training-data.sh DATA_DIR.
# A finished cycle (its ladder.json exists) is skipped, so a rerun continues; about 110 min on
# an idle 2-core machine.
# Usage: methods/lccnet/train-accuracy.sh [DATA_DIR] [WEIGHTS_DIR] [CALIBENCH_BINARY]
set -euo pipefail
data=${1:-out/learn/data}
weights=${2:-out/learn/weights}
bin=${3:-build/bin/calibench}

frames() {  # training sequences up to street $1 and suburban $2, as --data options
  local args=(--data "$data/train-street-101")
  for s in $(seq 102 "$1"); do args+=(--data "$data/train-street-$s"); done
  for s in $(seq 201 "$2"); do args+=(--data "$data/train-suburban-$s"); done
  printf '%s\n' "${args[@]}"
}
mapfile -t first < <(frames 115 208)  # 372 frames
mapfile -t more < <(frames 139 224)   # 1012 frames
mapfile -t all < <(frames 163 240)    # 1652 frames
common=(--method lccnet --preset small --val "$data/val-street-903" --ranges 20,1.5 --batch 8
        --schedule cosine --threads 2 --workers 1 --max-val-samples 24)
stage=stage1_20deg_1.5m.pt

cycle() {  # out init epochs lr seed data...
  local out=$1 init=$2 epochs=$3 lr=$4 seed=$5
  shift 5
  if [ -f "$weights/$out/ladder.json" ]; then echo "train-accuracy: $out done"; return; fi
  local init_args=()
  if [ -n "$init" ]; then init_args=(--init "$weights/$init/$stage"); fi
  "$bin" train-ladder "${common[@]}" "$@" --epochs "$epochs" --lr "$lr" --seed "$seed" \
    "${init_args[@]}" --out "$weights/$out"
}
cycle lccnet-small-s3 "" 120 1e-3 7 "${first[@]}"
cycle lccnet-small-s3-ft lccnet-small-s3 20 3e-4 8 "${more[@]}"
cycle lccnet-small-s3-ft2 lccnet-small-s3-ft 20 1.5e-4 9 "${more[@]}"
cycle lccnet-small-s3-ft3 lccnet-small-s3-ft2 14 1e-4 10 "${all[@]}"
echo "train-accuracy: evaluate with"
echo "  $bin sweep validate/specs/learned-heldout.yaml --out out/learn/sweeps/learned-heldout"
