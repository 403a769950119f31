# The classical targetless baselines (issue #22) on a generated synthetic street: edge
# alignment (methods/edges) and mutual information (methods/mutual_info), each fitting 5
# frames jointly (joint_frames: 5) from 2 deg / 0.2 m, and both as a refinement stage after
# the perturbed oracle (sigma 0.5 deg / 2 cm per axis, isotropic), against the oracle alone.
#
#   calibench sweep validate/specs/classical-baselines.yaml --out out/classical-sim
#   calibench summarize out/classical-sim
#
# The sequence: the generator's default street (kitti-p2 camera, HDL-64E), 8 frames 0.3 s
# apart, generated into out/classical-sim-street on first use.
seed: 2226
trials_per_frame: 2
protocols: [uniform]
ranges: [2deg/0.2m]
success_thresholds: [0.3deg/3cm, 0.5deg/5cm, 1deg/2.5cm]
datasets:
  - label: sim-street
    domain: sim
    path: ../../out/classical-sim-street
    generate: {preset: default, frames: 8, frame_interval_s: 0.3}
methods:
  - name: edges
    label: edges-joint5
    joint_frames: 5
  - name: mutual_info
    label: mi-joint5
    joint_frames: 5
  - name: perturbed-oracle
    label: oracle
    settings: &oracle
      rotation_deg: {distribution: gaussian3d, sigma: 0.5}
      translation_cm: {distribution: gaussian3d, sigma: 2.0}
  - name: perturbed-oracle
    label: oracle+edges
    settings: *oracle
    joint_frames: 5
    refine: edges
    # Near the start: two levels, the first rotation only (methods/edges/README.md).
    refine_settings: {levels: 2, coarse_blur_px: 3, rotation_only_levels: 1}
  - name: perturbed-oracle
    label: oracle+mi
    settings: *oracle
    joint_frames: 5
    refine: mutual_info
