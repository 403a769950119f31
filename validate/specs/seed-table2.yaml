# The seed study's Table 2 (Karramreddy & Mitchell) as a sweep: RegNet, CalibNet and LCCNet
# from 25 deg / 1.5 m, Calib-Anything from 10 deg / 0.5 m, uniform per axis (the study's
# protocol), on synthetic street sequences and the real KITTI object frames, with the identity
# baseline at both ranges. `calibench report` lays the result out as Table 2: the published and
# re-run figures (reports/data/published.yaml) beside calibench's sim and real figures with
# 95% bootstrap CIs, failure rates and conservative means.
#
#   calibench sweep validate/specs/seed-table2.yaml --out out/seed-table2
#   calibench report out/seed-table2 --out out/seed-table2/report
#
# Weights: the learned methods read ladders from out/learn/weights/ (ignored by git); train
# them as the method READMEs describe (`calibench train-ladder --method M ... --out
# out/learn/weights/M/`) or link your own there. LCCNet's ladder starts at 20 deg / 1.5 m: a
# 25 deg start is outside what its first network was trained for, and the report's Table 2
# says so on the row. No method is told the range (no `knows_range`): Calib-Anything searches
# its own configured range, the paper's +-5 deg rotation search by default.
#
# Trials: 2 sequences x 5 frames + 3 real frames, 10 trials each: 100 sim and 30 real trials
# per method and range, enough for a percentile-bootstrap CI of the mean. Paths are relative
# to this file; the sequences are generated into out/ the first time and reused afterwards.
seed: 2023
trials_per_frame: 10
protocols: [uniform]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-street-a
    domain: sim
    path: ../../out/seed-table2/data/sim-street-a
    generate: {preset: default, frames: 5, seed: 911}
  - label: sim-street-b
    domain: sim
    path: ../../out/seed-table2/data/sim-street-b
    generate: {preset: default, frames: 5, seed: 912}
  - label: kitti-object
    domain: real
    path: ../../../shared/data/kitti-object
methods:
  - {name: identity, ranges: [25deg/1.5m, 10deg/0.5m]}
  - name: regnet
    ranges: [25deg/1.5m]
    settings: {weights: ../../out/learn/weights/regnet/ladder.json, device: cpu, threads: 2}
  - name: calibnet
    ranges: [25deg/1.5m]
    settings: {weights: ../../out/learn/weights/calibnet/ladder.json, device: cpu, threads: 2}
  - name: lccnet
    ranges: [25deg/1.5m]
    settings: {weights: ../../out/learn/weights/lccnet/ladder.json, device: cpu, threads: 2}
  - name: calib-anything
    ranges: [10deg/0.5m]
    settings: {masks: builtin}
