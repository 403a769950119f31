# Calib-Anything on the real KITTI object frames, built-in segmenter, multi-frame joint: the
# trial's frame 000001 and the frame after it (000002; joint_frames: 2, the validator fills
# Context::extra_frames) are scored with one extrinsic, at 5deg/0.2m and 10deg/0.5m, uniform
# per axis, 5 trials per range.
#
# Why not all three frames (real-joint3.yaml): the validator refuses to fit frames jointly
# unless their T_cam_lidar agree to 1e-9 (Eigen isApprox), and 000008's calib file prints the
# same KITTI calibration with more digits (7.533744908869e-03 for 7.533745000000e-03): the
# matrices differ by about 3e-8, so every joint set that holds 000008 is refused (checked:
# "joint_frames: frame 000008 has another T_cam_lidar than frame 000001; ...").
#
#   nice -n 19 calibench sweep methods/calib_anything/sweeps/real-joint.yaml \
#       --out /work/scratch/ca/sweep-real-joint --threads 1
#   calibench summarize /work/scratch/ca/sweep-real-joint
seed: 2026
trials_per_frame: 5
protocols: [uniform]
ranges: [5deg/0.2m, 10deg/0.5m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: kitti-object
    domain: real
    path: ../../../../shared/data/kitti-object
    frames: [0]
methods:
  - name: calib-anything
    label: ca-builtin-joint2
    joint_frames: 2
    settings: {masks: builtin}
