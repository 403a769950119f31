# Issue 26: single-frame Calib-Anything with the built-in segmenter, the range NOT told to the
# method, uniform per axis from 10 deg / 0.5 m and from 5 deg / 0.2 m: the default profile
# (calibench: mutual-information segment term, coverage factor, coarse-to-fine schedule) against
# the paper's score and schedule (profile: paper) and the identity, on two generated streets of
# the kitti preset that no tuning used (4 frames each, a new street every frame, 2 s apart) and
# on the shared real KITTI object frames. The sequences (generated with the kitti preset as it
# was before the texture_contrast change of 2026-12-21, ed866a2):
#
#   calibench generate --preset kitti --frames 4 --vary-scene frame --frame-interval 2 \
#       --seed 2701 --out /work/scratch/ca26/hold-a          # 2702: hold-b
#
#   calibench sweep methods/calib_anything/sweeps/single-frame-profiles.yaml \
#       --out /work/scratch/ca26/sweep-profiles --threads 2
seed: 2601
trials_per_frame: 2
protocols: [uniform]
ranges: [10deg/0.5m, 5deg/0.2m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-hold-a
    domain: sim
    path: /work/scratch/ca26/hold-a
  - label: sim-hold-b
    domain: sim
    path: /work/scratch/ca26/hold-b
  - label: kitti-object
    domain: real
    path: ../../../../shared/data/kitti-object
methods:
  - name: identity
  - name: calib-anything
    label: ca
    settings: {masks: builtin}
  - name: calib-anything
    label: ca-paper
    settings: {masks: builtin, profile: paper}
