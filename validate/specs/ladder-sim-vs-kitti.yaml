# The validator's done criterion: a generated synthetic sequence and the real KITTI object
# frames in ../shared/data/kitti-object, the identity baseline and the perturbed oracle, the
# LCCNet ladder and all three decalibration protocols.
#
#   calibench sweep validate/specs/ladder-sim-vs-kitti.yaml --out out/ladder-sim-vs-kitti
#   calibench summarize out/ladder-sim-vs-kitti
#
# Paths are relative to this file. The synthetic sequence is generated into
# out/validate-sim-street (ignored by git) the first time and reused afterwards.
seed: 2026
trials_per_frame: 10
protocols: [uniform, magnitude, fixed]
ranges: [lccnet-ladder]          # 20deg/1.5m, 10deg/1m, 5deg/0.5m, 2deg/0.2m, 1deg/0.1m
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-street
    domain: sim
    path: ../../out/validate-sim-street
    generate: {preset: default, frames: 3}
  - label: kitti-object
    domain: real
    path: ../../../shared/data/kitti-object
methods:
  - identity
  - name: perturbed-oracle
    settings:
      rotation_deg: {distribution: halfnormal, sigma: 0.5}
      translation_cm: {distribution: halfnormal, sigma: 2.0}
      failure_rate: 0.02
