#!/usr/bin/env bash
# Training data for the learned methods (issue #27): a set of generated street sequences, either
# as before (the default preset) or calibrated to KITTI and domain-randomised (the kitti preset
# with --randomize-per-frame: sun and sky, exposure, noise, blur, material colours and
# reflectivities, texture scale, street density per frame, the rig's mounting per sequence).
#
#   scripts/make-training-data.sh OUT [default|kitti-randomized] [SEQUENCES] [FRAMES] [SEED]
#
# Sequence i goes to OUT/NN with seed SEED + i (calibench generate --sequences); every
# sequence has its own T_cam_lidar (--vary-extrinsic 5,0.2) and street (--vary-scene
# sequence), frames 0.5 s apart. Resumable: run it again after an interruption.
set -euo pipefail
out="${1:?usage: $0 OUT [default|kitti-randomized] [SEQUENCES] [FRAMES] [SEED]}"
flavour="${2:-kitti-randomized}"
sequences="${3:-24}"
frames="${4:-16}"
seed="${5:-101}"
calibench="${CALIBENCH:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/build/bin/calibench}"
case "$flavour" in
  default) extra=(--preset default) ;;
  kitti-randomized) extra=(--preset kitti --randomize-per-frame) ;;
  *) echo "$0: flavour must be default or kitti-randomized, not '$flavour'" >&2; exit 2 ;;
esac
resume=()
[ -d "$out" ] && resume=(--resume)
exec "$calibench" generate "${extra[@]}" --sequences "$sequences" --frames "$frames" \
  --seed "$seed" --vary-scene sequence --vary-extrinsic 5,0.2 --frame-interval 0.5 \
  --out "$out" "${resume[@]}"
