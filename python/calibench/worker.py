"""calibench.worker: write a calibration method as a Python function and let calibench run it.

    import numpy as np
    from calibench.worker import serve

    def calibrate(frame, T_init, context):
        ...                      # frame.points, frame.image, frame.K, context.seed, ...
        return T_est             # 4 x 4 (or a Result with stages and diagnostics)

    if __name__ == "__main__":
        serve(calibrate, name="my-method", version="1.0")

and in a sweep spec:  {name: external, settings: {command: [python3, my_method.py]}}.

serve() speaks the worker protocol of methods/external/PROTOCOL.md on stdin/stdout. It moves
everything else that would go to stdout (print, C libraries) to stderr, which calibench
writes to the worker's log, so that no stray output can break the protocol. An exception in
the function is that trial's failure (the traceback goes to the log); the worker goes on.
"""
import json
import os
import sys
import traceback
from collections import OrderedDict

import numpy as np

PROTOCOL_VERSION = 1

__all__ = ["serve", "Result", "Stage", "TrialFrame", "TrialContext", "PROTOCOL_VERSION"]


class Stage:
    """One stage of a multi-stage method: its name, T_est (4 x 4) and seconds."""

    def __init__(self, name, T_est, seconds=0.0):
        self.name, self.T_est, self.seconds = str(name), T_est, float(seconds)


class Result:
    """What a method function may return instead of a bare T_est."""

    def __init__(self, T_est=None, ok=True, failure_reason=None, stages=(), diagnostics=None,
                 iterations=None, converged=None):
        self.T_est = T_est
        self.ok = bool(ok)
        self.failure_reason = failure_reason
        self.stages = list(stages)
        self.diagnostics = dict(diagnostics or {})
        self.iterations = iterations
        self.converged = converged


class _Cache:
    """The last few arrays read, by path: calibench names files by their content, so a frame
    used by many trials is read once."""

    def __init__(self, size=8):
        self.size, self.items = size, OrderedDict()

    def get(self, key, load):
        if key in self.items:
            self.items.move_to_end(key)
            return self.items[key]
        value = load()
        self.items[key] = value
        while len(self.items) > self.size:
            self.items.popitem(last=False)
        return value


class TrialFrame:
    """A frame as a worker gets it. Files are read on first use of `points` or `image`.

    points: N x 4 float32 (x, y, z, reflectance) in the LiDAR frame; image: H x W x 3 uint8
    BGR (None for LiDAR-only frames); K: 3 x 3; camera: calibench.CameraModel; width, height.
    There is no ground truth: T_cam_lidar is None.
    """

    T_cam_lidar = None

    def __init__(self, message, cache=None):
        self.message = message
        self.dataset = message.get("dataset", "")
        self.id = message.get("id", "")
        self.index = message.get("index", 0)
        self.timestamp = message.get("timestamp", 0.0)
        self.image_path = message.get("image")
        self.scan_path = message["scan"]
        self.camera_file = message.get("camera_file")
        cam = message["camera"]
        self.camera_dict = cam
        self.width, self.height = int(cam["width"]), int(cam["height"])
        self.K = np.array(cam["K"], dtype=np.float64)
        self.P = np.array(cam["P"], dtype=np.float64) if "P" in cam else None
        self._cache = cache or _Cache()

    @property
    def camera(self):
        from . import CameraModel
        return CameraModel.from_dict(self.camera_dict)

    @property
    def points(self):
        return self._cache.get(("points", self.scan_path), lambda: np.fromfile(
            self.scan_path, dtype="<f4").reshape(-1, 4))

    @property
    def image(self):
        if self.image_path is None:
            return None
        from . import read_image
        return self._cache.get(("image", self.image_path), lambda: read_image(self.image_path))

    def __repr__(self):
        return f"TrialFrame({self.dataset} {self.id})"


class TrialContext:
    """seed (for anything random), trial_id, worker (1-based), extra_frames (TrialFrames, when
    the worker asked for them), max_rotation_rad / max_translation_m (the decalibration
    range, None unless the sweep's spec allows the method to know it)."""

    def __init__(self, message, extra_frames, worker):
        self.trial_id = message["id"]
        self.seed = message.get("seed", 0)
        self.extra_frames = extra_frames
        self.worker = worker
        r = message.get("range")
        self.max_rotation_rad = None if r is None else float(r["max_rotation_rad"])
        self.max_translation_m = None if r is None else float(r["max_translation_m"])


def _matrix(T):
    return np.asarray(T, dtype=np.float64).reshape(4, 4).tolist()


def _reply(trial_id, out):
    reply = {"type": "result", "id": trial_id}
    if isinstance(out, dict):
        out = Result(**out)
    if not isinstance(out, Result):
        out = Result(T_est=out)
    reply["ok"] = out.ok
    if out.T_est is not None:
        reply["T_est"] = _matrix(out.T_est)
    if out.failure_reason:
        reply["failure_reason"] = str(out.failure_reason)
    if out.stages:
        stages = []
        for s in out.stages:
            if isinstance(s, dict):
                s = Stage(**s)
            elif not isinstance(s, Stage):
                s = Stage(*s)
            stages.append({"name": s.name, "T_est": _matrix(s.T_est), "seconds": s.seconds})
        reply["stages"] = stages
    if out.diagnostics:
        reply["diagnostics"] = {str(k): float(v) for k, v in out.diagnostics.items()}
    if out.iterations is not None:
        reply["iterations"] = int(out.iterations)
    if out.converged is not None:
        reply["converged"] = bool(out.converged)
    return reply


def serve(fn, name, version="0", extra_frames=False, input=None, output=None):
    """Runs `fn(frame, T_init, context) -> T_est` for every trial calibench sends, until
    calibench says shutdown or closes stdin. `name` and `version` go into the handshake;
    `extra_frames=True` asks for the other frames of joint calibration. `input` / `output`
    default to stdin / stdout (tests may pass text streams)."""
    if output is None:
        # The protocol keeps a private copy of stdout; fd 1 (print, C extensions) goes to
        # stderr from here on.
        out_fd = os.dup(1)
        os.dup2(2, 1)
        sys.stdout = sys.stderr
        output = os.fdopen(out_fd, "w", buffering=1)
    if input is None:
        input = sys.stdin
    worker = int(os.environ.get("CALIBENCH_WORKER", "0"))

    def send(message):
        output.write(json.dumps(message) + "\n")
        output.flush()

    hello = input.readline()
    if not hello:
        return
    try:
        theirs = json.loads(hello)
    except ValueError:
        print(f"calibench.worker: the first line is not calibench's handshake: {hello!r}",
              file=sys.stderr)
        return
    if theirs.get("protocol") != PROTOCOL_VERSION:
        print(f"calibench.worker: calibench speaks protocol {theirs.get('protocol')}, this "
              f"package {PROTOCOL_VERSION}", file=sys.stderr)
    send({"type": "hello", "protocol": PROTOCOL_VERSION, "method": str(name),
          "version": str(version), "extra_frames": bool(extra_frames)})
    cache = _Cache()
    for line in input:
        if not line.strip():
            continue
        message = json.loads(line)
        kind = message.get("type")
        if kind == "shutdown":
            return
        if kind != "trial":
            print(f"calibench.worker: ignoring a message of type {kind!r}", file=sys.stderr)
            continue
        trial_id = message["id"]
        try:
            frame = TrialFrame(message["frame"], cache)
            extra = [TrialFrame(f, cache) for f in message.get("extra_frames", [])]
            context = TrialContext(message, extra, worker)
            T_init = np.array(message["T_init"], dtype=np.float64)
            reply = _reply(trial_id, fn(frame, T_init, context))
        except Exception as e:  # the trial fails, the worker goes on
            traceback.print_exc(file=sys.stderr)
            reply = {"type": "result", "id": trial_id, "ok": False,
                     "failure_reason": f"{type(e).__name__}: {e}"}
        send(reply)
