# Calib-Anything on the three real KITTI object frames (../shared/data/kitti-object), built-in
# segmenter, single frame, at 5deg/0.2m (the issue's target) and 10deg/0.5m, uniform per
# axis, 3 trials per frame and range.
#
#   nice -n 19 calibench sweep methods/calib_anything/sweeps/real.yaml \
#       --out /work/scratch/ca/sweep-real --threads 1
#   calibench summarize /work/scratch/ca/sweep-real
seed: 2026
trials_per_frame: 3
protocols: [uniform]
ranges: [5deg/0.2m, 10deg/0.5m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: kitti-object
    domain: real
    path: ../../../../shared/data/kitti-object
methods:
  - name: calib-anything
    label: ca-builtin
    settings: {masks: builtin}
