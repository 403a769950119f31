# Issue 26: single-frame Calib-Anything with the built-in segmenter from 10 deg / 0.5 m, uniform
# per axis, the range NOT told to the method (no knows_range: it searches its own configured
# range), against the identity, on two generated streets of the kitti preset (4 frames each, a
# new street every frame, 2 s apart) and on the shared real KITTI object frames. The "before"
# figures in the README ran this spec's calib-anything entry (defaults) through
# validate::run_sweep. The sequences:
#
#   calibench generate --preset kitti --frames 4 --vary-scene frame --frame-interval 2 \
#       --seed 2601 --out /work/scratch/ca26/tune-a        # 2602: tune-b
#   (held out, for a later check: seeds 2701 and 2702, hold-a and hold-b)
#
#   calibench sweep methods/calib_anything/sweeps/single-frame-10deg.yaml \
#       --out /work/scratch/ca26/sweep-10deg --threads 2
#   calibench summarize /work/scratch/ca26/sweep-10deg
seed: 2601
trials_per_frame: 2
protocols: [uniform]
ranges: [10deg/0.5m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-tune-a
    domain: sim
    path: /work/scratch/ca26/tune-a
  - label: sim-tune-b
    domain: sim
    path: /work/scratch/ca26/tune-b
  - label: kitti-object
    domain: real
    path: ../../../../shared/data/kitti-object
methods:
  - name: identity
  - name: calib-anything
    label: ca
    settings: {masks: builtin}
