# LCCNet alone on the held-out data of methods/lccnet/README.md "Accuracy": the network of
# methods/lccnet/train-accuracy.sh after each of its four cycles, and its two-stage ladders
# (cycle 4's network, then the 10 deg / 1.0 m stage after its first and second cycle), each
# second stage also alone, beside the identity baseline,
# on the same draws as learned-heldout.yaml (seed 77, 4 trials per frame, uniform 20 deg / 1.5 m),
# and at 10 deg / 1.0 m, the range of the second stage.
# None of street 901, canyon 902 and 904, suburban 905 was the validation set of any cycle
# (that is street 903); 904 and 905 were generated in the sixth session, after all training.
#
#   ln -sfn /work/scratch/learn out/learn      # data and weights live outside the repo
#   calibench sweep validate/specs/lccnet-heldout.yaml --out out/learn/sweeps/lccnet-heldout
#   calibench summarize --by-dataset out/learn/sweeps/lccnet-heldout
#
# Paths are relative to this file (../../out = the repository's ignored out/ folder).
seed: 77
trials_per_frame: 4
protocols: [uniform]
ranges: [20deg/1.5m, 10deg/1.0m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-street-901
    domain: sim
    path: ../../out/learn/data/heldout-street-901
  - label: sim-canyon-902
    domain: sim
    path: ../../out/learn/data/heldout-canyon-902
  - label: sim-canyon-904
    domain: sim
    path: ../../out/learn/data/heldout-canyon-904
  - label: sim-suburban-905
    domain: sim
    path: ../../out/learn/data/heldout-suburban-905
  - label: kitti-object
    domain: real
    path: ../../../shared/data/kitti-object
methods:
  - identity
  - name: lccnet
    label: lccnet-cycle1
    settings: {weights: ../../out/learn/weights/lccnet-small-s3/ladder.json, device: cpu, threads: 2}
  - name: lccnet
    label: lccnet-cycle2
    settings: {weights: ../../out/learn/weights/lccnet-small-s3-ft/ladder.json, device: cpu, threads: 2}
  - name: lccnet
    label: lccnet-cycle3
    settings: {weights: ../../out/learn/weights/lccnet-small-s3-ft2/ladder.json, device: cpu, threads: 2}
  - name: lccnet
    label: lccnet-cycle4
    settings: {weights: ../../out/learn/weights/lccnet-small-s3-ft3/ladder.json, device: cpu, threads: 2}
  - name: lccnet
    label: lccnet-ladder2
    settings: {weights: ../../out/learn/weights/lccnet-small-ladder2/ladder.json, device: cpu, threads: 2}
  - name: lccnet
    label: lccnet-stage2-alone
    settings: {weights: ../../out/learn/weights/lccnet-small-ladder2/stage2_10deg_1.0m.pt, device: cpu, threads: 2}
  - name: lccnet
    label: lccnet-ladder2-ft
    settings: {weights: ../../out/learn/weights/lccnet-small-ladder2-ft/ladder.json, device: cpu, threads: 2}
  - name: lccnet
    label: lccnet-stage2-ft-alone
    settings: {weights: ../../out/learn/weights/lccnet-small-ladder2-ft/stage2_10deg_1.0m.pt, device: cpu, threads: 2}
