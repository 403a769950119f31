# The reference weights (weights/, issue #20) on held-out data: the ladder of each learned
# method as it ships (no `weights` given: the reference ladder, sha256-checked), and each first
# stage alone, beside the identity baseline; uniform per axis in +-20 deg / +-1.5 m.
# The synthetic sets are scene presets (canyon, suburban) and seeds (5001, 5002) that no training
# used (the training data is street only, seeds 1001-1096; validation street 3001); street 5003 is
# the training scene preset with a new seed, to show the scene gap apart. The real
# KITTI frames are measured as they come out: that is the sim-to-real gap, not a target.
#
#   scripts/train-reference.sh out/ref              # data, training, export (resumable)
#   calibench sweep validate/specs/reference-heldout.yaml --out out/ref/sweeps/reference-heldout
#   calibench summarize --by-dataset out/ref/sweeps/reference-heldout
#
# Paths are relative to this file (../../out = the repository's ignored out/ folder).
seed: 2026
trials_per_frame: 4
protocols: [uniform]
ranges: [20deg/1.5m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-canyon-5001
    domain: sim
    path: ../../out/ref/data/heldout-canyon-5001
  - label: sim-suburban-5002
    domain: sim
    path: ../../out/ref/data/heldout-suburban-5002
  - label: sim-street-5003
    domain: sim
    path: ../../out/ref/data/heldout-street-5003
  - label: kitti-object
    domain: real
    path: ../../../shared/data/kitti-object
methods:
  - identity
  - {name: lccnet, settings: {device: cpu, threads: 2}}
  - {name: lccnet, label: lccnet-stage1, settings: {weights: ../../out/ref/export/lccnet/stage1_20deg_1.5m.pt, device: cpu, threads: 2}}
  # What fp16 storage costs: the same ladder as trained, in fp32.
  - {name: lccnet, label: lccnet-fp32, settings: {weights: ../../out/ref/train/lccnet/ladder.json, device: cpu, threads: 2}}
  - {name: regnet, settings: {device: cpu, threads: 2}}
  - {name: regnet, label: regnet-stage1, settings: {weights: ../../out/ref/export/regnet/stage1_20deg_1.5m.pt, device: cpu, threads: 2}}
  - {name: regnet, label: regnet-fp32, settings: {weights: ../../out/ref/train/regnet/ladder.json, device: cpu, threads: 2}}
# CalibNet joins here when its reference ladder ships (methods/calibnet/README.md).
