"""calibench: datasets, frames, decalibration and metrics for LiDAR-camera calibration.

    import calibench
    ds = calibench.open_dataset("sim/seq00")
    frame = ds[0]
    frame.points      # N x 4 float32 (x, y, z, reflectance), LiDAR frame, no copy
    frame.image       # H x W x 3 uint8, BGR
    frame.K, frame.T_cam_lidar, frame.depth, frame.semantic_mask, frame.labels
    sampler = calibench.DecalibrationSampler("2deg/0.1m", "uniform", seed=7)
    T_init = sampler.perturb(frame.T_cam_lidar, 0)
    calibench.pose_errors(T_init, frame.T_cam_lidar)   # {'rotation_deg': ..., ...}

A method written in Python becomes a calibench method with calibench.worker.serve(fn); see
methods/external/README.md.
"""
from ._calibench import (  # noqa: F401
    PROTOCOLS,
    CameraModel,
    ConfigError,
    DataError,
    Dataset,
    DecalibrationSampler,
    Error,
    Frame,
    __version__,
    camera_preset,
    open_dataset,
    pose_errors,
    project_points,
    read_image,
)

#: The worker protocol version this package speaks (methods/external/PROTOCOL.md).
PROTOCOL_VERSION = 1
