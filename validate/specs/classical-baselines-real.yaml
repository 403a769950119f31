# The classical targetless baselines (issue #22) on the three real KITTI object frames
# (../shared/data/kitti-object), single frame, from 2 deg / 0.2 m, 5 trials per frame, and as
# a refinement after the perturbed oracle (sigma 0.5 deg / 2 cm).
#
#   calibench sweep validate/specs/classical-baselines-real.yaml --out out/classical-real
#   calibench summarize out/classical-real
seed: 2226
trials_per_frame: 5
protocols: [uniform]
ranges: [2deg/0.2m]
success_thresholds: [0.3deg/3cm, 0.5deg/5cm, 1deg/2.5cm]
datasets:
  - label: kitti-object
    domain: real
    path: ../../../shared/data/kitti-object
methods:
  - name: edges
  - name: mutual_info
    label: mi
  - name: perturbed-oracle
    label: oracle
    settings: &oracle
      rotation_deg: {distribution: gaussian3d, sigma: 0.5}
      translation_cm: {distribution: gaussian3d, sigma: 2.0}
  - name: perturbed-oracle
    label: oracle+edges
    settings: *oracle
    refine: edges
    # Rotation only: on these single frames (no ego velocity) a free translation on the
    # second level drifts (7 of 15 diverged, the rest 10.7 cm; methods/edges/README.md).
    refine_settings: {levels: 2, coarse_blur_px: 3, rotation_only_levels: 2}
  - name: perturbed-oracle
    label: oracle+mi
    settings: *oracle
    refine: mutual_info
