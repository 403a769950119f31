#!/usr/bin/env bash
# The generated sequences the learned methods were trained and evaluated on (methods/lccnet,
# regnet, calibnet READMEs, "Accuracy, third session"), through `calibench generate`:
#   training, 1652 frames in 103 sequences, each with its own T_cam_lidar (+-5 deg / +-0.2 m
#   around the KITTI-like rig):
#     street 101: 20 frames, a new street and sun every frame, 0.1 s apart;
#     street 102-163 and suburban 201-240: 16 frames 0.5 s apart, one street per sequence
#     (RegNet and CalibNet were trained on the 1012 frames up to street 139 / suburban 224,
#     LCCNet's last training cycle on all 1652);
#   validation during training (--val): street 903, 12 frames, a new street every frame;
#   held out (evaluation only, never --val): street 901 and canyon 902 (a preset never trained
#   on), 12 frames each, a new street every frame; added in the sixth session, the same way:
#   canyon 904 and suburban 905.
# Usage: methods/learning/make-training-data.sh OUT_DIR [CALIBENCH_BINARY]
# About 3 s per sequence on 2 cores; existing complete sequences are kept.
set -euo pipefail
out=${1:?usage: make-training-data.sh OUT_DIR [CALIBENCH_BINARY]}
bin=${2:-build/bin/calibench}
gen() {  # name scene seed frames variation interval
  if [ -f "$out/$1/manifest.json" ] && grep -q '"complete": true' "$out/$1/manifest.json"; then return; fi
  "$bin" generate --scene "$2" --seed "$3" --frames "$4" --vary-scene "$5" --frame-interval "$6" \
    --vary-extrinsic 5,0.2 --quiet --resume --out "$out/$1"
}
gen val-street-903 street 903 12 frame 0.1
gen heldout-street-901 street 901 12 frame 0.1
gen heldout-canyon-902 canyon 902 12 frame 0.1
gen heldout-canyon-904 canyon 904 12 frame 0.1
gen heldout-suburban-905 suburban 905 12 frame 0.1
gen train-street-101 street 101 20 frame 0.1
for s in $(seq 102 163); do gen "train-street-$s" street "$s" 16 sequence 0.5; done
for s in $(seq 201 240); do gen "train-suburban-$s" suburban "$s" 16 sequence 0.5; done
echo "make-training-data: $(ls -d "$out"/train-* | wc -l) training, 1 validation and 4 held-out sequences in $out"
