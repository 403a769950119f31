# The learned methods' accuracy sweep (methods/{lccnet,regnet,calibnet}/README.md, "Accuracy"): held-out
# generated sequences (street and canyon, seeds not used for training) and the real KITTI
# object frames, with the weights trained as described in the README.
#
#   ln -sfn /work/scratch/learn out/learn      # data and weights live outside the repo
#   calibench sweep methods/lccnet/sweeps/heldout-tiny.yaml --out out/learn/sweeps/heldout-tiny
#   calibench summarize out/learn/sweeps/heldout-tiny
#
# Paths are relative to this file (../../../out = the repo's ignored out/ folder).
seed: 77
trials_per_frame: 4
protocols: [uniform]
ranges: [20deg/1.5m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-street-901
    domain: sim
    path: ../../../out/learn/data/heldout-street-901
  - label: sim-canyon-902
    domain: sim
    path: ../../../out/learn/data/heldout-canyon-902
  - label: kitti-object
    domain: real
    path: ../../../../shared/data/kitti-object
methods:
  - identity
  - name: lccnet
    settings: {weights: ../../../out/learn/weights/lccnet-tiny/ladder.json, device: cpu, threads: 1}
  - name: regnet
    settings: {weights: ../../../out/learn/weights/regnet-tiny/ladder.json, device: cpu, threads: 1}
  - name: calibnet
    settings: {weights: ../../../out/learn/weights/calibnet-tiny/ladder.json, device: cpu, threads: 1}
