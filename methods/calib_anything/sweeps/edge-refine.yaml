# Issue 26, fourth round: Calib-Anything's default profile followed by the edge refinement
# (edge_refine), with the lateral translation free and held, single frame, the range not told.
# "Before" is each trial's search result from its stage list. Sequences (the kitti preset of
# 2026-12-21, after auto-exposure):
#
#   calibench generate --preset kitti --frames 4 --vary-scene frame --frame-interval 2 \
#       --seed 2701 --out /work/scratch/ca26/hold-2701          # 2702: hold-2702
#   calibench sweep methods/calib_anything/sweeps/edge-refine.yaml --out OUT --threads 1
seed: 2601
trials_per_frame: 2
protocols: [uniform]
ranges: [10deg/0.5m, 5deg/0.2m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - {label: sim-hold-a, domain: sim, path: /work/scratch/ca26/hold-2701}
  - {label: sim-hold-b, domain: sim, path: /work/scratch/ca26/hold-2702}
  - {label: kitti-object, domain: real, path: ../../../../shared/data/kitti-object}
methods:
  - name: identity
  - name: calib-anything
    label: ca-edge
    settings: {masks: builtin, edge_refine: {enabled: true}}
  - name: calib-anything
    label: ca-edge-rot
    settings: {masks: builtin, edge_refine: {enabled: true, translation_range_m: 0}}
