# All four methods side by side on held-out data (methods/{lccnet,regnet,calibnet}/README.md,
# "Accuracy"): generated street and canyon sequences whose seeds (and, for canyon, preset)
# were never trained on, and the three real KITTI object frames. The learned methods use the
# weights trained as described in their READMEs; Calib-Anything uses its built-in segmenter,
# one frame per calibration (it is built for small errors: this range is far outside it).
#
#   ln -sfn /work/scratch/learn out/learn      # data and weights live outside the repo
#   calibench sweep validate/specs/learned-heldout.yaml --out out/learn/sweeps/learned-heldout
#   calibench summarize out/learn/sweeps/learned-heldout
#   calibench report out/learn/sweeps/learned-heldout --out out/learn/reports/learned-heldout
#
# Paths are relative to this file (../../out = the repository's ignored out/ folder).
seed: 77
trials_per_frame: 4
protocols: [uniform]
ranges: [20deg/1.5m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-street-901
    domain: sim
    path: ../../out/learn/data/heldout-street-901
  - label: sim-canyon-902
    domain: sim
    path: ../../out/learn/data/heldout-canyon-902
  - label: kitti-object
    domain: real
    path: ../../../shared/data/kitti-object
methods:
  - identity
  - name: lccnet                # four training cycles (README): the final network
    settings: {weights: ../../out/learn/weights/lccnet-small-s3-ft3/ladder.json, device: cpu, threads: 2}
  - name: lccnet                # the same network after cycle 3
    label: lccnet-cycle3
    settings: {weights: ../../out/learn/weights/lccnet-small-s3-ft2/ladder.json, device: cpu, threads: 2}
  - name: lccnet                # ... after cycle 2
    label: lccnet-cycle2
    settings: {weights: ../../out/learn/weights/lccnet-small-s3-ft/ladder.json, device: cpu, threads: 2}
  - name: lccnet                # ... and after cycle 1 (120 epochs on 372 frames)
    label: lccnet-cycle1
    settings: {weights: ../../out/learn/weights/lccnet-small-s3/ladder.json, device: cpu, threads: 2}
  - name: regnet
    settings: {weights: ../../out/learn/weights/regnet-tiny-s3/ladder.json, device: cpu, threads: 2}
  - name: calibnet
    settings: {weights: ../../out/learn/weights/calibnet-tiny-s3/ladder.json, device: cpu, threads: 2}
  - name: calib-anything
    settings: {masks: builtin}
