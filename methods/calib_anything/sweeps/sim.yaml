# Calib-Anything on a generated synthetic street sequence: ground-truth instance masks (the
# segmentation oracle) and the built-in segmenter, at 10deg/0.5m and 5deg/0.5m, uniform per
# axis, 2 frames x 10 trials = 20 trials per (masks, range).
#
#   nice -n 19 calibench sweep methods/calib_anything/sweeps/sim.yaml \
#       --out /work/scratch/ca/sweep-sim --threads 1
#   calibench summarize /work/scratch/ca/sweep-sim
#
# The sequence: 3 frames of the generator's default preset (street scene, KITTI-like camera
# and HDL-64E), as `calibench generate --frames 3 --out /work/scratch/ca/sim-street` writes it
# (this copy: the validator's out/validate-sim-street, generated with its spec's
# `generate: {preset: default, frames: 3}` before the renderer's current settings changes;
# a `generate:` block here would refuse it, as its manifest lacks the new settings).
# --threads 1 runs one trial at a time; each calibration uses all cores for its search.
seed: 2026
trials_per_frame: 10
protocols: [uniform]
ranges: [10deg/0.5m, 5deg/0.5m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-street
    domain: sim
    path: /work/scratch/ca/sim-street
    frames: [0, 1]
methods:
  - name: calib-anything
    label: ca-gt
    settings: {masks: gt}
  - name: calib-anything
    label: ca-builtin
    settings: {masks: builtin}
