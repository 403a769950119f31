# Published and independently re-run errors of the four methods, shown beside calibench's
# numbers in the report's paper-style table. Every entry cites its source. Units: degrees
# (mean rotation error) and centimetres (mean translation error). `range` is the maximum
# decalibration the numbers were measured from, in calibench's label form ("20deg/1.5m").
# kind: published (the authors' paper) or rerun (an independent re-implementation / re-run).
sources:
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
  seed-study-rerun: >-
    The seed study behind calibench: independent re-runs of the public implementations on
    KITTI under a common protocol.
entries:
  - {method: regnet, kind: published, range: 20deg/1.5m, rot_deg: 0.28, trans_cm: 6.0, source: regnet-paper,
     note: "KITTI raw 2011_09_26, five-network iterative refinement"}
  - {method: regnet, kind: rerun, range: 25deg/1.5m, rot_deg: 4.28, trans_cm: 83.0, source: seed-study-rerun,
     note: "public re-implementation"}
  - {method: calibnet, kind: published, range: 10deg/0.2m, rot_deg: 0.41, trans_cm: 4.3, source: calibnet-paper,
     note: "iterative model, never released"}
  - {method: calibnet, kind: rerun, range: 25deg/1.5m, rot_deg: 4.07, trans_cm: 4.99, source: seed-study-rerun,
     note: "gitouni/CalibNet_pytorch"}
  - {method: lccnet, kind: published, range: 20deg/1.5m, rot_deg: 0.017, trans_cm: 0.297, source: lccnet-paper,
     note: "five networks 20/10/5/2/1, KITTI odometry 00"}
  - {method: lccnet, kind: rerun, range: 20deg/1.5m, rot_deg: 2.35, trans_cm: 6.5, source: projfusion-rerun,
     note: "reported as 2.1-2.6 deg and 6-7 cm"}
  - {method: calib-anything, kind: published, range: 10deg/0.5m, rot_deg: 0.168, trans_cm: 10.4, source: calib-anything-paper,
     note: "zero training, SAM masks"}
  - {method: calib-anything, kind: rerun, range: 10deg/0.5m, rot_deg: 0.77, trans_cm: 26.0, source: seed-study-rerun,
     note: "OpenCalib/CalibAnything"}
