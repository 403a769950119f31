# Calib-Anything on a generated synthetic street sequence: ground-truth instance masks (the
# segmentation oracle) and the built-in segmenter, at 10deg/0.5m and 5deg/0.5m, uniform per
# axis, 2 frames x 10 trials = 20 trials per (masks, range).
#
#   nice -n 19 calibench sweep methods/calib_anything/sweeps/sim.yaml \
#       --out /work/scratch/ca/sweep-sim --threads 1
#   calibench summarize /work/scratch/ca/sweep-sim
#
# Paths are relative to this file; the sequence is generated into /work/scratch/ca/sim-street
# on first use and reused afterwards. --threads 1 runs one trial at a time; each calibration
# uses all cores for its own search.
seed: 2026
trials_per_frame: 10
protocols: [uniform]
ranges: [10deg/0.5m, 5deg/0.5m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-street
    domain: sim
    path: /work/scratch/ca/sim-street
    generate: {preset: default, frames: 3}
    frames: [0, 1]
methods:
  - name: calib-anything
    label: ca-gt
    settings: {masks: gt}
  - name: calib-anything
    label: ca-builtin
    settings: {masks: builtin}
