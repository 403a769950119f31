#!/usr/bin/env bash
# The reference weights in weights/ (issue #20), from a clean clone: regenerates the training,
# validation and held-out data, trains the `lean` ladder of each learned method and exports it
# in fp16 to WORK_DIR/export; scripts/ship-reference.sh then measures it through the validator
# and puts it into weights/.
#
#   scripts/train-reference.sh [WORK_DIR] [METHOD...]        (default: out/ref, all three)
#   scripts/train-reference.sh WORK_DIR data                  (the data only)
#   TRAINING_DATA=default scripts/train-reference.sh WORK_DIR lccnet-stage1
#       the same stage on the default preset's data, unrandomised (issue #27's comparison,
#       scripts/compare-training-data.sh); held-out and validation sets follow the flavour.
#       STAGE1_EPOCHS=N sets that stage's budget (40, the reference's, by default).
#
# Every step is resumable: kill it at any point and run the same command again; finished
# sequences and stages are kept and an interrupted stage continues exactly (train --resume).
# Expected wall time on 2 idle cores, from the epochs measured (each method's README,
# "Reference weights"): data 10 min; lccnet about 32 min (40 + 12 + 12 epochs of 27-29 s on an
# idle AMD EPYC, 2026-12-21; about 100 s per epoch on the older, loaded machine); regnet about
# 100 min (46 epochs of about 130 s, older machine); calibnet about 2.5 hours (20 epochs of
# about 440 s, older machine: network, and the Earth Mover's Sinkhorn per sample).
# Altogether at most about 5 hours; each stage resumes where a kill left it.
#
# Data (calibench generate, the `kitti` preset calibrated to KITTI's statistics, render/README.md):
#   training   96 street sequences x 16 frames, seeds 1001-1096, domain-randomised per frame
#              (scripts/make-training-data.sh ... kitti-randomized 96 16 1001), each with its
#              own T_cam_lidar within +-5 deg / +-0.2 m of the KITTI-like rig;
#   validation street seed 3001, 24 frames, a new street every frame (--val only);
#   held out   canyon seed 5001 and suburban seed 5002, 16 frames each: scene presets and
#              seeds no training used; judged by validate/specs/reference-heldout.yaml.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
work="${1:-$root/out/ref}"
shift || true
methods=("$@")
[ ${#methods[@]} -eq 0 ] && methods=(lccnet regnet calibnet)
bin="${CALIBENCH:-$root/build/bin/calibench}"
data="$work/data"
flavour="${TRAINING_DATA:-kitti-randomized}"
case "$flavour" in
  kitti-randomized) preset=kitti; randomize=(--randomize-per-frame) ;;
  default) preset=default; randomize=() ;;
  *) echo "$0: TRAINING_DATA must be kitti-randomized or default, not '$flavour'" >&2; exit 2 ;;
esac

gen() {  # OUT ARGS...: one sequence, skipped when complete
  local out="$1"; shift
  if [ -f "$out/manifest.json" ] && grep -q '"complete": true' "$out/manifest.json"; then return; fi
  local resume=(); [ -d "$out" ] && resume=(--resume)
  "$bin" generate --preset "$preset" --vary-extrinsic 5,0.2 --quiet "$@" --out "$out" "${resume[@]}"
}
echo "[data] $data ($flavour)"
gen "$data/val-street-3001" --scene street --seed 3001 --frames 24 --vary-scene frame "${randomize[@]}"
CALIBENCH="$bin" "$root/scripts/make-training-data.sh" "$data/train" "$flavour" 96 16 1001 >/dev/null
gen "$data/heldout-canyon-5001" --scene canyon --seed 5001 --frames 16 --vary-scene frame
gen "$data/heldout-suburban-5002" --scene suburban --seed 5002 --frames 16 --vary-scene frame
# Street with a seed no training used: the training scene preset, for the scene gap.
gen "$data/heldout-street-5003" --scene street --seed 5003 --frames 16 --vary-scene frame
[ "${methods[*]}" = data ] && { echo "[done] data in $data"; exit 0; }
train_args=()
for d in "$data"/train/*/; do train_args+=(--data "${d%/}"); done

# One network per stage: stage 1 from scratch at 20 deg / 1.5 m, stage 2 fine-tuned from stage 1
# at 10 deg / 1.0 m; each a cosine cycle, Adam, batch 8, 2 LibTorch threads, 1 loader thread.
stage() {  # METHOD K RANGE EPOCHS LR SEED [EXTRA...]
  local m="$1" k="$2" range="$3" epochs="$4" lr="$5" seed="$6"; shift 6
  local out="$work/train/$m/stage${k}.pt"
  local resume=(); [ -f "$out.json" ] && resume=(--resume)
  echo "[$m] stage $k: $range, $epochs epochs, lr $lr, seed $seed"
  "$bin" train --method "$m" --preset lean "${train_args[@]}" --val "$data/val-street-3001" \
    --range "$range" --epochs "$epochs" --batch 8 --lr "$lr" --schedule cosine --threads 2 \
    --workers 1 --max-val-samples 24 --seed "$seed" --out "$out" "$@" "${resume[@]}"
}
for m in "${methods[@]}"; do
  case "$m" in
    lccnet-stage1)  # stage 1 alone, not exported (issue #27's comparison)
      stage lccnet 1 20,1.5 "${STAGE1_EPOCHS:-40}" 1e-3 7
      continue ;;
    lccnet)
      # The paper's ladder (METHODS.md: 20/1.5, 10/1.0, 5/0.5, 2/0.2, 1/0.1 m) to its third
      # range, each stage fine-tuned from the one before; a fourth at 2 deg / 0.2 m measured no
      # better (methods/lccnet/README.md, "The third stage").
      stage lccnet 1 20,1.5 40 1e-3 7
      stage lccnet 2 10,1.0 12 3e-4 8 --init "$work/train/lccnet/stage1.pt"
      stage lccnet 3 5,0.5 12 3e-4 9 --init "$work/train/lccnet/stage2.pt" ;;
    regnet)
      # Stage 1 as the shipped ladder was trained: 8 epochs, then resumed to 40 (a warm restart
      # of the cosine schedule at epoch 9; resuming a finished stage is a no-op).
      stage regnet 1 20,1.5 8 1e-3 7 --set rotation_weight=100
      stage regnet 1 20,1.5 40 1e-3 7 --set rotation_weight=100
      stage regnet 2 10,1.0 6 3e-4 8 --set rotation_weight=100 --init "$work/train/regnet/stage1.pt" ;;
    calibnet)
      # The Earth Mover's cloud term (methods/calibnet/README.md): Chamfer's left translation
      # unlearnt (0.93-1.02x after 8 + 2 epochs).
      stage calibnet 1 20,1.5 14 1e-3 7 --set earth_movers=true
      stage calibnet 2 10,1.0 6 3e-4 8 --set earth_movers=true \
        --init "$work/train/calibnet/stage1.pt" ;;
    *) echo "$0: unknown method '$m' (lccnet, regnet, calibnet, lccnet-stage1, data)" >&2; exit 2 ;;
  esac
  stages=()  # stage1.pt, stage2.pt, ... in order, up to the first one missing
  k=1
  while [ -f "$work/train/$m/stage$k.pt" ]; do
    stages+=("$work/train/$m/stage$k.pt")
    k=$((k + 1))
  done
  "$bin" make-ladder "${stages[@]}" --out "$work/train/$m/ladder.json"
  "$bin" export-weights "$work/train/$m/ladder.json" --precision fp16 --out "$work/export/$m"
done
echo "[done] ladders in $work/export; copy them into weights/ with scripts/ship-reference.sh"
