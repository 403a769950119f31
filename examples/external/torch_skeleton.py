#!/usr/bin/env python3
"""How a PyTorch calibration network is wrapped as a calibench external method.

THIS SKELETON CANNOT RUN HERE: calibench's machines have no PyTorch for Python (Debian ships
LibTorch for C++ only, and there is no PyPI), so `import torch` fails and the script says so
and exits with status 2. Where PyTorch is installed, it runs: replace `Net` with your model and
`--weights` with your checkpoint. The untrained Net below regresses a correction from the
image and the projected depth; it is the shape of the code, not a method that calibrates.

    methods:
      - {name: external, label: my-net,
         settings: {command: [python3, examples/external/torch_skeleton.py, --weights, w.pt],
                    workers: 2, timeout_s: 60}}

The pattern: load the network once, at start-up (the worker is persistent, so this happens
once per worker, not once per trial); turn each trial's frame into tensors; run the network
under torch.no_grad(); compose its correction with T_init; return a 4 x 4 rotation-exact
transform (calibench refuses rotations that are off orthonormal by more than 1e-6, so build
the rotation from a quaternion or rotation vector, never from raw network outputs).
"""
import argparse
import sys

import numpy as np

try:
    import torch
except ImportError:
    torch = None


def depth_image(frame, T, shape):
    """LiDAR depth projected through T into the image (H x W float32, 0 where no point)."""
    h, w = shape
    pts = frame.points[:, :3].astype(np.float64)
    p = pts @ T[:3, :3].T + T[:3, 3]
    uvw = p @ frame.P[:, :3].T + frame.P[:, 3]
    z = uvw[:, 2]
    keep = z > 0.5
    u = np.rint(uvw[keep, 0] / z[keep]).astype(int)
    v = np.rint(uvw[keep, 1] / z[keep]).astype(int)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    out = np.zeros((h, w), dtype=np.float32)
    out[v[inside], u[inside]] = z[keep][inside]
    return out


def quaternion_to_rotation(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def make_net():
    class Net(torch.nn.Module):
        """Image (3 channels) + depth (1 channel) -> quaternion (4) and translation (3)."""

        def __init__(self):
            super().__init__()
            self.features = torch.nn.Sequential(
                torch.nn.Conv2d(4, 16, 5, stride=2, padding=2), torch.nn.ReLU(),
                torch.nn.Conv2d(16, 32, 3, stride=2, padding=1), torch.nn.ReLU(),
                torch.nn.AdaptiveAvgPool2d(1))
            self.head = torch.nn.Linear(32, 7)

        def forward(self, x):
            return self.head(self.features(x).flatten(1))

    return Net()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", help="a state_dict saved with torch.save")
    parser.add_argument("--check", action="store_true",
                        help="build the network and exit (tells whether it can run here)")
    args = parser.parse_args()
    if torch is None:
        print("torch_skeleton.py: PyTorch is not installed here, so this skeleton cannot run "
              "on this machine; it shows how a model is wrapped (see the file's docstring)",
              file=sys.stderr)
        return 2
    net = make_net().eval()
    if args.weights:
        net.load_state_dict(torch.load(args.weights, map_location="cpu"))
    if args.check:
        return 0

    from calibench.worker import serve

    def calibrate(frame, T_init, context):
        h, w = frame.height, frame.width
        image = torch.from_numpy(frame.image[:, :, ::-1].copy()).permute(2, 0, 1).float() / 255
        depth = torch.from_numpy(depth_image(frame, T_init, (h, w)))[None] / 80.0
        with torch.no_grad():
            out = net(torch.cat([image, depth])[None])[0].double().numpy()
        correction = np.eye(4)
        correction[:3, :3] = quaternion_to_rotation(np.array([1.0, 0, 0, 0]) + out[:4])
        correction[:3, 3] = out[4:]
        return correction @ T_init

    serve(calibrate, name="torch-skeleton", version="0.1")
    return 0


if __name__ == "__main__":
    sys.exit(main())
