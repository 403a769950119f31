#!/usr/bin/env python3
"""edge-align: a LiDAR-camera calibration method in Python with numpy only, run by calibench
as an external method (methods/external/README.md).

The idea is Levinson & Thrun's (RSS 2013): where the LiDAR range jumps (a depth
discontinuity), the image should have an edge. Each candidate T_cam_lidar is scored by the
image-gradient field at the projections of the LiDAR edge points, weighted by the size of
their range jump; a greedy search over a small grid of rotations and translations around
T_init climbs that score, coarse to fine.

    methods:
      - {name: external, label: edge-align,
         joint_frames: 3,   # optional: fit each frame together with the next two
         settings: {command: [python3, examples/external/edge_align.py], workers: 2}}

Measured (tests/external/test_python.py, a generated street, 2 deg / 0.1 m starts): see
methods/external/README.md.
"""
import sys

import numpy as np

from calibench.worker import Result, Stage, serve


def grey(image):
    return image.astype(np.float32).mean(axis=2)


def gradient_magnitude(g):
    gx = np.zeros_like(g)
    gy = np.zeros_like(g)
    gx[:, 1:-1] = g[:, 2:] - g[:, :-2]
    gy[1:-1, :] = g[2:, :] - g[:-2, :]
    return np.hypot(gx, gy)


def shift(a, dy, dx):
    """a moved by (dy, dx), zeros shifted in."""
    out = np.zeros_like(a)
    h, w = a.shape
    ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
    xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    out[yd, xd] = a[ys, xs]
    return out


def smooth(g, passes):
    """`passes` of a 5-point box filter: rendered and real textures have fine edges that no
    depth discontinuity explains; this keeps the object outlines."""
    for _ in range(passes):
        g = (g + shift(g, 0, 1) + shift(g, 0, -1) + shift(g, 1, 0) + shift(g, -1, 0)) / 5.0
    return g


def edge_field(image, radius, gamma):
    """Image edges spread into a basin: E = max over pixels q of edge(q) * gamma^d(p, q) (the
    inverse distance transform of Levinson & Thrun, by repeated 8-neighbour dilation), blended
    1/3 : 2/3 with the raw edges so that the peak stays sharp."""
    passes = max(1, int(round(image.shape[1] / 150.0)))  # 4 at 621 px wide, 8 for KITTI
    edges = gradient_magnitude(smooth(grey(image), passes))
    scale = np.percentile(edges, 99.0)
    edges = np.clip(edges / max(scale, 1e-6), 0.0, 1.0)
    field = edges.copy()
    for _ in range(radius):
        grown = field
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            grown = np.maximum(grown, shift(field, dy, dx) * gamma)
        for dy, dx in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            grown = np.maximum(grown, shift(field, dy, dx) * gamma ** 1.414)
        field = grown
    return edges / 3.0 + field * (2.0 / 3.0)


def scan_neighbour_stride(xyz):
    """calibench's and KITTI's scans list each laser's returns in firing order, or each
    firing's lasers together. The stride to the next point of the same laser is the one of
    1, 16, 32, 64 with the nearest neighbours."""
    best, best_d = 1, np.inf
    for stride in (1, 16, 32, 64):
        if len(xyz) <= 2 * stride:
            continue
        d = np.median(np.linalg.norm(xyz[stride:] - xyz[:-stride], axis=1))
        if d < best_d:
            best, best_d = stride, d
    return best


def lidar_edges(points, min_jump_m=0.3):
    """Points where the range drops against a scan neighbour (the near side of a depth
    discontinuity), with weights sqrt(jump): Levinson & Thrun's X_i = max(r_{i-1} - r_i,
    r_{i+1} - r_i, 0)^(1/2)."""
    xyz = points[:, :3].astype(np.float64)
    r = np.linalg.norm(xyz, axis=1)
    s = scan_neighbour_stride(xyz)
    jump = np.zeros_like(r)
    jump[s:-s] = np.maximum(np.maximum(r[:-2 * s] - r[s:-s], r[2 * s:] - r[s:-s]), 0.0)
    keep = (jump > min_jump_m) & (r > 1.0)
    return xyz[keep], np.sqrt(np.minimum(jump[keep], 10.0))


def rotation(rv):
    """Rodrigues: rotation vector (rad) to a 3x3 rotation."""
    angle = np.linalg.norm(rv)
    if angle < 1e-12:
        return np.eye(3)
    k = rv / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def perturbation(x):
    """T_delta for x = (rx, ry, rz, tx, ty, tz), applied in the camera frame as the
    decalibration is (T = T_delta * T_init)."""
    T = np.eye(4)
    T[:3, :3] = rotation(x[:3])
    T[:3, 3] = x[3:]
    return T


class Scorer:
    def __init__(self, frame, radius, gamma):
        self.field = edge_field(frame.image, radius, gamma)
        self.xyz, self.weight = lidar_edges(frame.points)
        self.P = frame.P if frame.P is not None else np.hstack([frame.K, np.zeros((3, 1))])
        self.h, self.w = self.field.shape

    def __call__(self, T):
        p = self.xyz @ T[:3, :3].T + T[:3, 3]
        uvw = p @ self.P[:, :3].T + self.P[:, 3]
        z = uvw[:, 2]
        front = z > 0.5
        u = uvw[front, 0] / z[front]
        v = uvw[front, 1] / z[front]
        inside = (u >= 0) & (u < self.w - 1) & (v >= 0) & (v < self.h - 1)
        u, v = u[inside], v[inside]
        # Bilinear: a translation of a fraction of a pixel still changes the score.
        u0, v0 = u.astype(np.int64), v.astype(np.int64)
        fu, fv = u - u0, v - v0
        F = self.field
        value = (F[v0, u0] * (1 - fu) * (1 - fv) + F[v0, u0 + 1] * fu * (1 - fv) +
                 F[v0 + 1, u0] * (1 - fu) * fv + F[v0 + 1, u0 + 1] * fu * fv)
        return float(np.sum(self.weight[front][inside] * value))


def greedy_search(score, T_init, steps, min_steps, bounds):
    """Coordinate-wise greedy climb over the grid {-2, -1, +1, +2} x step per parameter;
    the steps halve when no move improves, until they reach min_steps."""
    x = np.zeros(6)
    best = score(perturbation(x) @ T_init)
    evaluations = 1
    steps = np.array(steps, dtype=np.float64)
    searched = [i for i in range(6) if steps[i] > 0]
    while any(steps[i] >= min_steps[i] for i in searched):
        improved = False
        for i in searched:
            for m in (-2, -1, 1, 2):
                y = x.copy()
                y[i] += m * steps[i]
                if np.linalg.norm(y[:3]) > bounds[0] or np.linalg.norm(y[3:]) > bounds[1]:
                    continue
                s = score(perturbation(y) @ T_init)
                evaluations += 1
                if s > best:
                    best, x, improved = s, y, True
        if not improved:
            steps = steps / 2.0
    return perturbation(x) @ T_init, best, evaluations


class JointScorer:
    """The sum of the scores of several frames of one rig (joint calibration)."""

    def __init__(self, frames, radius, gamma):
        self.scorers = [Scorer(f, radius, gamma) for f in frames]
        self.n_edges = sum(len(s.weight) for s in self.scorers)

    def __call__(self, T):
        return sum(s(T) for s in self.scorers)


def calibrate(frame, T_init, context):
    frames = [frame] + list(context.extra_frames)
    if any(f.image is None for f in frames):
        return Result(ok=False, failure_reason="edge-align needs camera images")
    # The search stays within the decalibration range where the spec tells it, else within
    # 5 deg / 0.3 m of T_init.
    max_rot = context.max_rotation_rad or np.radians(5.0)
    max_trans = context.max_translation_m or 0.3
    bounds = (1.5 * max_rot, 1.5 * max_trans)
    # Basin radii from the image scale: about 1.6 and 0.5 degrees of rotation in pixels.
    fx = float(frame.K[0, 0])
    coarse_radius = int(np.clip(fx * np.radians(1.6), 4, 40))
    fine_radius = int(np.clip(fx * np.radians(0.5), 2, 12))
    stages = []
    T = np.asarray(T_init, dtype=np.float64)
    evaluations = 0
    # Coarse: rotation only (it moves the image most; translation there only wanders).
    # Fine: rotation and translation in small steps.
    for name, radius, gamma, step_deg, step_m in (("coarse", coarse_radius, 0.9, 0.5, 0.0),
                                                  ("fine", fine_radius, 0.7, 0.1, 0.02)):
        scorer = JointScorer(frames, radius, gamma)
        if scorer.n_edges < 30:
            return Result(ok=False, failure_reason=f"only {scorer.n_edges} LiDAR edge points")
        steps = [np.radians(step_deg)] * 3 + [step_m] * 3
        min_steps = [np.radians(step_deg) / 4] * 3 + [step_m / 4] * 3  # two halvings
        T, best, n = greedy_search(scorer, T, steps, min_steps, bounds)
        evaluations += n
        stages.append(Stage(name, T))
    return Result(T_est=T, stages=stages,
                  diagnostics={"score": best, "edge_points": scorer.n_edges, "frames": len(frames),
                               "evaluations": evaluations},
                  iterations=evaluations)


if __name__ == "__main__":
    if len(sys.argv) > 1:
        sys.exit("edge_align.py takes no arguments: calibench starts it as a worker")
    # Extra frames are used where the spec fits several frames jointly (joint_frames: N).
    serve(calibrate, name="edge-align", version="1.0", extra_frames=True)
