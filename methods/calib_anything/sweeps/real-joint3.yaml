# Calib-Anything on the real KITTI object frames, built-in segmenter, multi-frame joint: each
# trial scores one extrinsic over the frame and the frames after it (joint_frames: 3, the
# validator fills Context::extra_frames; the three frames share one calibration), at 5deg/0.2m
# and 10deg/0.5m, uniform per axis, 3 trials per frame and range.
#
#   calibench sweep methods/calib_anything/sweeps/real-joint3.yaml \
#       --out /work/scratch/ca/sweep-real-joint3 --threads 2
#   calibench summarize /work/scratch/ca/sweep-real-joint3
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
    label: ca-builtin-joint3
    joint_frames: 3
    settings: {masks: builtin}
