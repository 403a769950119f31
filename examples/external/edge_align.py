#!/usr/bin/env python3
"""edge-align: a LiDAR-camera calibration method in Python with numpy only, run by calibench
as an external method (methods/external/README.md).

The idea is Levinson & Thrun's (RSS 2013): where the LiDAR range jumps (a depth
discontinuity), the image should have an edge. Each candidate T_cam_lidar is scored by the
image-gradient field at the projections of the LiDAR edge points, weighted by the size of
their range jump. A greedy search climbs that score around T_init, coarse to fine:

  1. coarse: rotation only, in a wide basin (rotation moves the image most);
  2. translation: rotation and translation together in a medium basin, started from the
     coarse result and from it moved 6 cm either way along each axis (seven climbs); the
     best score wins, since the score has local maxima a few centimetres apart where a
     rotation partly makes up for a translation;
  3. fine: a narrow basin and small steps.

    methods:
      - {name: external, label: edge-align,
         joint_frames: 3,   # optional: fit each frame together with the next two
         settings: {command: [python3, edge_align.py], workers: 2}}   # beside the spec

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
    """Edge points where the range drops against a scan neighbour (the near side of a depth
    discontinuity), with weights sqrt(jump): Levinson & Thrun's X_i = max(r_{i-1} - r_i,
    r_{i+1} - r_i, 0)^(1/2). The object's outline lies between the near return and its far
    neighbour, so the edge point is put halfway between the two rays, at the near range
    (the near return itself sits up to one beam step inside the outline)."""
    xyz = points[:, :3].astype(np.float64)
    r = np.linalg.norm(xyz, axis=1)
    s = scan_neighbour_stride(xyz)
    unit = xyz / np.maximum(r, 1e-9)[:, None]
    step = np.median(np.linalg.norm(unit[s:] - unit[:-s], axis=1))  # one beam step (rad)
    out, weight = [], []
    for side in (-1, 1):  # the neighbour before, then after
        idx = np.arange(s, len(r) - s)
        nb = idx + side * s
        jump = r[nb] - r[idx]
        # a neighbour more than 1.5 steps away is across a missing return: no outline there
        near_rays = np.linalg.norm(unit[nb] - unit[idx], axis=1) < 1.5 * step
        keep = (jump > min_jump_m) & (r[idx] > 1.0) & near_rays
        i, n = idx[keep], nb[keep]
        mid = unit[i] + unit[n]
        mid /= np.linalg.norm(mid, axis=1)[:, None]
        out.append(mid * r[i][:, None])
        weight.append(np.sqrt(np.minimum(jump[keep], 10.0)))
    return np.vstack(out), np.concatenate(weight)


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


_cache = {}


def cached(key, make, size=64):
    """A small cache across trials: a worker sees the same frames again and again (each frame
    is an extra frame of its neighbours' trials). calibench names the files by content."""
    if key not in _cache:
        if len(_cache) >= size:
            _cache.pop(next(iter(_cache)))
        _cache[key] = make()
    return _cache[key]


class Scorer:
    def __init__(self, frame, radius, gamma):
        image_key = getattr(frame, "image_path", None) or id(frame)
        scan_key = getattr(frame, "scan_path", None) or id(frame)
        self.field = cached(("field", image_key, radius, gamma),
                            lambda: edge_field(frame.image, radius, gamma))
        self.xyz, self.weight = cached(("edges", scan_key), lambda: lidar_edges(frame.points))
        self.P = frame.P if frame.P is not None else np.hstack([frame.K, np.zeros((3, 1))])
        self.h, self.w = self.field.shape
        self.flat = np.ascontiguousarray(self.field, dtype=np.float64).ravel()

    def scores(self, Ts):
        """The scores of a batch of transforms (B x 4 x 4) at once."""
        M = np.einsum("ij,bjk->bik", self.P, Ts)  # B x 3 x 4: P T
        uvw = M[:, :, :3] @ self.xyz.T + M[:, :, 3:]  # B x 3 x N
        z = uvw[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u, v = uvw[:, 0] / z, uvw[:, 1] / z
        inside = (z > 0.5) & (u >= 0) & (u < self.w - 1) & (v >= 0) & (v < self.h - 1)
        u, v = np.where(inside, u, 0.0), np.where(inside, v, 0.0)
        # Bilinear: a translation of a fraction of a pixel still changes the score.
        u0, v0 = u.astype(np.int64), v.astype(np.int64)
        fu, fv = u - u0, v - v0
        i = v0 * self.w + u0
        F = self.flat
        top = F.take(i) * (1 - fu) + F.take(i + 1) * fu
        bottom = F.take(i + self.w) * (1 - fu) + F.take(i + self.w + 1) * fu
        value = top * (1 - fv) + bottom * fv
        return (value * inside) @ self.weight


def bounds_about(T_init, T, bounds):
    """The search bounds (about T_init) as bounds on a perturbation of T: what is left of them."""
    D = T @ np.linalg.inv(T_init)
    angle = np.arccos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1, 1))
    return (max(bounds[0] - angle, 0.0), max(bounds[1] - np.linalg.norm(D[:3, 3]), 0.0))


def greedy_search(score, T_init, steps, min_steps, bounds):
    """Coordinate-wise greedy climb over the grid {-2, -1, +1, +2} x step per parameter (the
    four moves of a parameter scored in one batch, the best taken if it improves); the steps
    halve when no move improves, until they fall below min_steps."""
    x = np.zeros(6)
    best = score.scores(T_init[None])[0]
    evaluations = 1
    steps = np.array(steps, dtype=np.float64)
    searched = [i for i in range(6) if steps[i] > 0]
    while any(steps[i] >= min_steps[i] for i in searched):
        improved = False
        for i in searched:
            moves = []
            for m in (-2, -1, 1, 2):
                y = x.copy()
                y[i] += m * steps[i]
                if np.linalg.norm(y[:3]) <= bounds[0] and np.linalg.norm(y[3:]) <= bounds[1]:
                    moves.append(y)
            if not moves:
                continue
            s = score.scores(np.stack([perturbation(y) @ T_init for y in moves]))
            evaluations += len(moves)
            k = int(np.argmax(s))
            if s[k] > best:
                best, x, improved = s[k], moves[k], True
        if not improved:
            steps = steps / 2.0
    return perturbation(x) @ T_init, float(best), evaluations


class JointScorer:
    """The sum of the scores of several frames of one rig (joint calibration)."""

    def __init__(self, frames, radius, gamma):
        self.scorers = [Scorer(f, radius, gamma) for f in frames]
        self.n_edges = sum(len(s.weight) for s in self.scorers)

    def scores(self, Ts):
        return sum(s.scores(Ts) for s in self.scorers)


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
    mid_radius = int(round(np.sqrt(coarse_radius * fine_radius)))
    stages = []
    T = np.asarray(T_init, dtype=np.float64)
    evaluations = 0
    r = np.radians
    # Coarse: rotation only, in a wide basin (rotation moves the image most).
    scorer = JointScorer(frames, coarse_radius, 0.9)
    if scorer.n_edges < 30:
        return Result(ok=False, failure_reason=f"only {scorer.n_edges} LiDAR edge points")
    T, best, n = greedy_search(scorer, T, [r(0.5)] * 3 + [0.0] * 3, [r(0.125)] * 3 + [1.0] * 3,
                               bounds)
    evaluations += n
    stages.append(Stage("coarse", T))
    # Translation: a medium basin, rotation and translation together, from the coarse result
    # and from it moved by 6 cm either way along each axis; the best score wins (the score has
    # local maxima a few centimetres apart, where a rotation partly makes up for a translation).
    scorer = JointScorer(frames, mid_radius, 0.8)
    candidates = []
    for axis in range(-1, 3):
        for sign in ((1,) if axis < 0 else (-1, 1)):
            x = np.zeros(6)
            if axis >= 0:
                x[3 + axis] = sign * 0.06
            start = perturbation(x) @ T
            Tc, sc, n = greedy_search(scorer, start, [r(0.2)] * 3 + [0.02] * 3,
                                      [r(0.1)] * 3 + [0.01] * 3,
                                      bounds_about(T_init, start, bounds))
            evaluations += n
            candidates.append((sc, Tc))
    best, T = max(candidates, key=lambda c: c[0])
    stages.append(Stage("translation", T))
    # Fine: a narrow basin, small steps.
    scorer = JointScorer(frames, fine_radius, 0.7)
    T, best, n = greedy_search(scorer, T, [r(0.1)] * 3 + [0.01] * 3,
                               [r(0.025)] * 3 + [0.0025] * 3, bounds_about(T_init, T, bounds))
    evaluations += n
    stages.append(Stage("fine", T))
    return Result(T_est=T, stages=stages,
                  diagnostics={"score": best, "edge_points": scorer.n_edges, "frames": len(frames),
                               "evaluations": evaluations},
                  iterations=evaluations)


if __name__ == "__main__":
    if len(sys.argv) > 1:
        sys.exit("edge_align.py takes no arguments: calibench starts it as a worker")
    # Extra frames are used where the spec fits several frames jointly (joint_frames: N).
    serve(calibrate, name="edge-align", version="2.0", extra_frames=True)
