# Published and independently re-run errors of the four methods, shown beside calibench's
# numbers in the report's Table 2 (the seed study's layout) and its literature table. Every
# entry cites its source. Units: degrees (mean rotation error) and centimetres (mean
# translation error). `range` is the maximum decalibration the numbers were measured from, in
# calibench's label form ("20deg/1.5m").
# kind: published (the figure the method's authors published) or rerun (an independent re-run).
# The entries with source `seed-study` are exactly the seed study's Table 2: its "published"
# column pair (the figures it quotes from each paper, with the ranges it gives them) and its
# "re-run" column pair (its own runs of the public code). The report's first table is built
# from them. Rows from other sources are extra and labelled as such.
sources:
  seed-study: >-
    Karramreddy & Mitchell, the seed study behind calibench, Table 2: the published figures of
    RegNet, CalibNet, LCCNet and Calib-Anything as the study quotes them, beside its own
    re-runs of the public code on KITTI (RegNet, CalibNet and LCCNet from 25 deg / 1.5 m,
    Calib-Anything from 10 deg / 0.5 m, uniform per axis).
  regnet-paper: >-
    N. Schneider, F. Piewak, C. Stiller, U. Franke, "RegNet: Multimodal Sensor Registration
    Using Deep Neural Networks", IEEE Intelligent Vehicles Symposium (IV), 2017.
  calibnet-paper: >-
    G. Iyer, R. K. Ram, J. K. Murthy, K. M. Krishna, "CalibNet: Geometrically Supervised
    Extrinsic Calibration using 3D Spatial Transformer Networks", IROS 2018.
  lccnet-paper: >-
    X. Lv, B. Wang, Z. Dou, D. Ye, S. Wang, "LCCNet: LiDAR and Camera Self-Calibration using
    Cost Volume Network", CVPR Workshops 2021 (code: github.com/IIPCVLAB/LCCNet).
  calib-anything-paper: >-
    Z. Luo, G. Yan, Y. Li, "Calib-Anything: Zero-training LiDAR-Camera Extrinsic Calibration
    Method Using Segment Anything", arXiv:2306.02656, 2023 (code: github.com/OpenCalib/CalibAnything).
  projfusion-rerun: >-
    gitouni/ProjFusion, tables/calibration_table_kitti.md: independent re-run of LCCNet on
    KITTI (about 2.1-2.6 deg and 6-7 cm; the midpoints are listed here).
entries:
  # The seed study's Table 2, exactly.
  - {method: regnet, kind: published, range: 20deg/1.5m, rot_deg: 0.28, trans_cm: 6.0, source: seed-study,
     note: "as quoted by the seed study"}
  - {method: regnet, kind: rerun, range: 25deg/1.5m, rot_deg: 4.28, trans_cm: 83.0, source: seed-study,
     note: "the seed study's re-run"}
  - {method: calibnet, kind: published, range: 20deg/0.2m, rot_deg: 0.41, trans_cm: 4.34, source: seed-study,
     note: "as quoted by the seed study"}
  - {method: calibnet, kind: rerun, range: 25deg/1.5m, rot_deg: 4.065, trans_cm: 4.99, source: seed-study,
     note: "the seed study's re-run"}
  - {method: lccnet, kind: published, range: 25deg/1.5m, rot_deg: 0.017, trans_cm: 0.297, source: seed-study,
     note: "as quoted by the seed study"}
  - {method: lccnet, kind: rerun, range: 25deg/1.5m, rot_deg: 0.0972, trans_cm: 0.9588, source: seed-study,
     note: "the seed study's re-run"}
  - {method: calib-anything, kind: published, range: 10deg/0.5m, rot_deg: 0.168, trans_cm: 10.4, source: seed-study,
     note: "as quoted by the seed study"}
  - {method: calib-anything, kind: rerun, range: 10deg/0.5m, rot_deg: 0.77, trans_cm: 26.0, source: seed-study,
     note: "the seed study's re-run"}
  # Where an original paper states another range than the seed study gives it.
  - {method: calibnet, kind: published, range: 10deg/0.2m, rot_deg: 0.41, trans_cm: 4.34, source: calibnet-paper,
     note: "the paper's own range (+-10 deg / +-0.2 m); iterative model, never released"}
  - {method: lccnet, kind: published, range: 20deg/1.5m, rot_deg: 0.017, trans_cm: 0.297, source: lccnet-paper,
     note: "the paper's own range (+-20 deg / +-1.5 m); five networks 20/10/5/2/1, KITTI odometry 00"}
  # Other independent re-runs.
  - {method: lccnet, kind: rerun, range: 20deg/1.5m, rot_deg: 2.35, trans_cm: 6.5, source: projfusion-rerun,
     note: "extra re-run (ProjFusion), reported as 2.1-2.6 deg and 6-7 cm"}
