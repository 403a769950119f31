# Ground-truth masks with the optional scored-points rejection (score.min_scored_ratio 0.6) on
# the generated street of sim.yaml, at 5deg/0.5m, 2 frames x 10 trials: does the oracle fail
# through masks dropping out of the score (see README)?
#
#   nice -n 19 calibench sweep methods/calib_anything/sweeps/sim-gt-scored.yaml \
#       --out /work/scratch/ca/sweep-sim-gt-scored --threads 1
seed: 2026
trials_per_frame: 10
protocols: [uniform]
ranges: [5deg/0.5m]
success_thresholds: [1deg/2.5cm, 2deg/5cm]
datasets:
  - label: sim-street
    domain: sim
    path: /work/scratch/ca/sim-street
    frames: [0, 1]
methods:
  - name: calib-anything
    label: ca-gt-scored0.6
    settings: {masks: gt, score: {min_scored_ratio: 0.6}}
