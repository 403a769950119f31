#!/usr/bin/env bash
# The LCCNet `small` stage of methods/lccnet/README.md "Accuracy", command for command: four
# cosine cycles of one 20 deg / 1.5 m network, each from the previous cycle's weights and on
# more frames, validated every epoch on val-street-903 (never on the held-out sets 901 and 902
# that the validator judges it on). Then two cycles of the ladder's second stage, 10 deg /
# 1.0 m, fine-tuned from cycle 4's network, and a two-stage ladder after each (session 6).
# Data: methods/learning/make-training-data.sh DATA_DIR. A finished cycle (its ladder.json
# exists) is skipped and an interrupted stage-2 cycle resumes, so a rerun continues; about
# 150 min on an idle 2-core machine.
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
common=(--method lccnet --preset small --val "$data/val-street-903" --batch 8
        --schedule cosine --threads 2 --workers 1 --max-val-samples 24)
stage=stage1_20deg_1.5m.pt

cycle() {  # out init epochs lr seed data...
  local out=$1 init=$2 epochs=$3 lr=$4 seed=$5
  shift 5
  if [ -f "$weights/$out/ladder.json" ]; then echo "train-accuracy: $out done"; return; fi
  local init_args=()
  if [ -n "$init" ]; then init_args=(--init "$weights/$init/$stage"); fi
  "$bin" train-ladder "${common[@]}" --ranges 20,1.5 "$@" --epochs "$epochs" --lr "$lr" --seed "$seed" \
    "${init_args[@]}" --out "$weights/$out"
}
cycle lccnet-small-s3 "" 120 1e-3 7 "${first[@]}"
cycle lccnet-small-s3-ft lccnet-small-s3 20 3e-4 8 "${more[@]}"
cycle lccnet-small-s3-ft2 lccnet-small-s3-ft 20 1.5e-4 9 "${more[@]}"
cycle lccnet-small-s3-ft3 lccnet-small-s3-ft2 14 1e-4 10 "${all[@]}"

# Stage 2 of the ladder (10 deg / 1.0 m): two cosine cycles like stage 1's, the first from
# cycle 4's stage-1 weights, the second from the first. After each, `make-ladder` writes a
# two-stage ladder whose stage 1 is cycle 4's network: lccnet-small-ladder2 and
# lccnet-small-ladder2-ft.
stage2=stage2_10deg_1.0m.pt
stage2_cycle() {  # out init_checkpoint epochs lr seed data...
  local ladder=$weights/$1 init=$2 epochs=$3 lr=$4 seed=$5
  shift 5
  if [ -f "$ladder/ladder.json" ]; then echo "train-accuracy: $(basename "$ladder") done"; return; fi
  mkdir -p "$ladder"
  local resume=()
  if [ -f "$ladder/$stage2.optim" ]; then resume=(--resume); fi
  "$bin" train "${common[@]}" --range 10,1.0 "$@" --epochs "$epochs" --lr "$lr" --seed "$seed" \
    --init "$init" "${resume[@]}" --out "$ladder/$stage2"
  "$bin" make-ladder "$weights/lccnet-small-s3-ft3/$stage" "$ladder/$stage2" \
    --out "$ladder/ladder.json"
}
stage2_cycle lccnet-small-ladder2 "$weights/lccnet-small-s3-ft3/$stage" 20 3e-4 11 "${more[@]}"
stage2_cycle lccnet-small-ladder2-ft "$weights/lccnet-small-ladder2/$stage2" 14 1e-4 12 "${all[@]}"
echo "train-accuracy: evaluate with"
echo "  $bin sweep validate/specs/lccnet-heldout.yaml --out out/learn/sweeps/lccnet-heldout"
