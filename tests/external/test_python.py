"""The calibench Python package and the external-method examples (run from ctest as
python.calibench, with PYTHONPATH at the build's python/ folder)."""
import io
import json
import os
import statistics
import subprocess
import sys

import numpy as np
import pytest

import calibench
from calibench.worker import Result, Stage, serve

SOURCE = os.environ.get("CALIBENCH_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
SHARED = os.environ.get("CALIBENCH_SHARED_DATA", os.path.join(SOURCE, "..", "shared", "data"))
CLI = os.environ.get("CALIBENCH_BIN", os.path.join(SOURCE, "build", "bin", "calibench"))
PYTHON = os.environ.get("CALIBENCH_PYTHON", sys.executable)
EXAMPLES = os.path.join(SOURCE, "examples", "external")


def read_kitti_calib(path):
    values = {}
    with open(path) as f:
        for line in f:
            if ":" in line:
                key, rest = line.split(":", 1)
                values[key.strip()] = np.array([float(x) for x in rest.split()])
    return values


def test_kitti_object_frames_as_numpy_match_the_calibration_files():
    root = os.path.join(SHARED, "kitti-object")
    ds = calibench.open_dataset(root)
    assert ds.layout == "object" and len(ds) == 3
    frame = ds[0]
    split = "training" if os.path.isdir(os.path.join(root, "training")) else ""
    calib = read_kitti_calib(os.path.join(root, split, "calib", frame.id + ".txt"))
    P2 = calib["P2"].reshape(3, 4)
    R0 = np.eye(4)
    R0[:3, :3] = calib["R0_rect"].reshape(3, 3)
    Tr = np.eye(4)
    Tr[:3, :] = calib["Tr_velo_to_cam"].reshape(3, 4)
    np.testing.assert_allclose(frame.K, P2[:, :3], atol=1e-9)
    np.testing.assert_allclose(frame.T_cam_lidar, R0 @ Tr, atol=1e-9)
    # Points: the .bin file's records, N x 4 float32, without a copy (the array's memory is
    # the frame's: two reads of the property share it).
    scan = np.fromfile(os.path.join(root, split, "velodyne", frame.id + ".bin"), dtype="<f4")
    pts = frame.points
    assert pts.dtype == np.float32 and pts.shape == (scan.size // 4, 4)
    np.testing.assert_array_equal(pts.ravel(), scan)
    assert not pts.flags["OWNDATA"] and np.shares_memory(pts, frame.points)
    img = frame.image
    assert img.dtype == np.uint8 and img.shape == (frame.height, frame.width, 3)
    assert frame.depth is None and frame.labels is None  # real data has no simulator truth
    assert ds[-1].id == ds.frame_id(2)
    with pytest.raises(IndexError):
        ds[3]


@pytest.fixture(scope="module")
def sim_sequence(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "seq"
    subprocess.run([CLI, "generate", "--preset", "fixture", "--frames", "2", "--out", str(out),
                    "--threads", "2", "--quiet"], check=True, capture_output=True)
    return str(out)


def test_generated_sequence_ground_truth_agrees_with_the_projection(sim_sequence):
    ds = calibench.open_dataset(sim_sequence)
    frame = ds[1]
    depth, labels = frame.depth, frame.labels
    assert depth.dtype == np.float32 and depth.shape == (frame.height, frame.width)
    assert frame.semantic_mask.dtype == np.uint16 and frame.instance_mask.shape == depth.shape
    assert labels.dtype == np.uint16 and labels.shape == (len(frame.points),)
    # Points projected with the ground truth land on pixels whose rendered depth is theirs.
    proj = calibench.project_points(frame.points, frame.camera, frame.T_cam_lidar)
    uv = np.rint(proj["uv"]).astype(int)
    d = depth[uv[:, 1], uv[:, 0]]
    seen = d > 0
    assert seen.sum() > 100
    rel = np.abs(d[seen] - proj["depth"][seen]) / proj["depth"][seen]
    assert np.median(rel) < 0.02


def test_sampler_protocols_and_both_translation_errors():
    T_gt = np.eye(4)
    T_gt[:3, :3] = [[0, -1, 0], [0, 0, -1], [1, 0, 0]]
    T_gt[:3, 3] = [0.27, -0.08, -0.06]
    fixed = calibench.DecalibrationSampler("2deg/0.1m", "fixed", seed=3)
    assert fixed.protocol == "fixed" and fixed.max_rotation_rad == pytest.approx(np.radians(2))
    for k in range(5):
        T_init = fixed.perturb(T_gt, k)
        np.testing.assert_allclose(T_init, fixed.sample(k) @ T_gt, atol=1e-12)
        e = calibench.pose_errors(T_init, T_gt)
        # E = T_init T_gt^-1 = T_delta: exactly the drawn magnitudes.
        assert e["rotation_deg"] == pytest.approx(2.0, abs=1e-9)
        assert e["translation_cm"] == pytest.approx(10.0, abs=1e-9)
        diff = np.linalg.norm(T_init[:3, 3] - T_gt[:3, 3]) * 100
        assert e["translation_diff_cm"] == pytest.approx(diff, abs=1e-9)
    assert e["translation_diff_cm"] != pytest.approx(e["translation_cm"], abs=1e-3)
    uniform = calibench.DecalibrationSampler("2,0.1", "uniform", seed=3)
    for k in range(20):
        e = calibench.pose_errors(uniform.perturb(T_gt, k), T_gt)
        assert max(abs(e["x_cm"]), abs(e["y_cm"]), abs(e["z_cm"])) <= 10.0 + 1e-9
        assert max(abs(e["roll_deg"]), abs(e["pitch_deg"]), abs(e["yaw_deg"])) <= 2.0 + 1e-9
    # Magnitude first, then direction: |rotation| and |translation| within the range, and
    # spread over it (not the fixed magnitudes).
    magnitude = calibench.DecalibrationSampler("2deg/0.1m", "magnitude", seed=3)
    assert magnitude.protocol == "magnitude"
    rotations = []
    for k in range(50):
        e = calibench.pose_errors(magnitude.perturb(T_gt, k), T_gt)
        assert e["rotation_deg"] <= 2.0 + 1e-9 and e["translation_cm"] <= 10.0 + 1e-9
        rotations.append(e["rotation_deg"])
    assert min(rotations) < 1.0 < max(rotations)
    # Same seed, same draws; pose_errors of the truth is zero.
    np.testing.assert_array_equal(uniform.sample(4),
                                  calibench.DecalibrationSampler("2,0.1", "uniform", 3).sample(4))
    assert calibench.pose_errors(T_gt, T_gt)["rotation_deg"] == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="gaussian"):
        calibench.DecalibrationSampler("2,0.1", "gaussian")
    with pytest.raises(ValueError, match="2deg"):
        calibench.DecalibrationSampler("2deg", "uniform")


def test_projection_is_the_pinhole_equation():
    K = np.array([[700.0, 0, 600], [0, 710, 180], [0, 0, 1]])
    cam = calibench.CameraModel(K, 1200, 360)
    pts = np.array([[0, 0, 10], [1, -0.5, 5], [0, 0, -3], [100, 0, 1]], dtype=np.float64)
    uv, ok = cam.project(pts)
    np.testing.assert_allclose(uv[0], [600, 180])
    np.testing.assert_allclose(uv[1], [600 + 700 * 0.2, 180 - 710 * 0.1])
    assert list(ok) == [True, True, False, False]
    # project_points: LiDAR points through T_cam_lidar, only those in the image.
    T = np.eye(4)
    T[:3, 3] = [0, 0, 1]
    proj = calibench.project_points(pts.astype(np.float32) - [0, 0, 1], cam, T)
    assert list(proj["index"]) == [0, 1]
    np.testing.assert_allclose(proj["depth"], [10, 5], rtol=1e-6)


def run_serve(fn, trials, **kw):
    lines = [json.dumps({"type": "hello", "protocol": 1, "calibench": "test", "worker": 1})]
    lines += [json.dumps(t) for t in trials] + [json.dumps({"type": "shutdown"})]
    out = io.StringIO()
    serve(fn, input=io.StringIO("\n".join(lines) + "\n"), output=out, **kw)
    return [json.loads(line) for line in out.getvalue().splitlines()]


def test_worker_serve_speaks_the_protocol(tmp_path):
    scan = tmp_path / "scan.bin"
    pts = np.arange(40, dtype=np.float32).reshape(10, 4)
    pts.tofile(scan)
    cam = {"width": 100, "height": 50, "K": [[50, 0, 50], [0, 50, 25], [0, 0, 1]],
           "P": [[50, 0, 50, 0], [0, 50, 25, 0], [0, 0, 1, 0]], "distortion": [0] * 5,
           "offset": [0, 0, 0]}
    T_init = np.eye(4)
    T_init[0, 3] = 0.5
    frame = {"dataset": "d", "id": "000003", "index": 3, "image": None, "scan": str(scan),
             "camera": cam}
    seen = {}

    def fn(f, T, ctx):
        if ctx.trial_id == 2:
            raise RuntimeError("no edges")
        seen["points"], seen["K"], seen["range"] = f.points, f.K, ctx.max_rotation_rad
        seen["extra"] = len(ctx.extra_frames)
        T2 = T.copy()
        T2[1, 3] = 0.25
        return Result(T_est=T2, stages=[Stage("coarse", T)], diagnostics={"score": 4})

    replies = run_serve(fn, [
        {"type": "trial", "id": 1, "seed": 9, "frame": frame, "T_init": T_init.tolist(),
         "range": {"max_rotation_rad": 0.1, "max_translation_m": 0.2},
         "extra_frames": [frame]},
        {"type": "trial", "id": 2, "seed": 9, "frame": frame, "T_init": T_init.tolist()},
    ], name="unit", version="2.1", extra_frames=True)
    assert replies[0] == {"type": "hello", "protocol": 1, "method": "unit", "version": "2.1",
                          "extra_frames": True}
    r1, r2 = replies[1], replies[2]
    assert r1["id"] == 1 and r1["ok"] is True
    assert r1["T_est"][0][3] == 0.5 and r1["T_est"][1][3] == 0.25
    assert r1["stages"][0]["name"] == "coarse" and r1["diagnostics"] == {"score": 4.0}
    np.testing.assert_array_equal(seen["points"], pts)
    assert seen["K"][0, 0] == 50 and seen["range"] == 0.1 and seen["extra"] == 1
    assert r2 == {"type": "result", "id": 2, "ok": False,
                  "failure_reason": "RuntimeError: no edges"}


def median_errors(records, method):
    rows = [r for r in records if r["method"] == method]
    assert rows and all(r["ok"] for r in rows), [r["failure_reason"] for r in rows]
    return (statistics.median(r["rot_err_deg"] for r in rows),
            statistics.median(r["trans_err_cm"] for r in rows))


def test_edge_align_example_beats_identity_in_a_sweep(tmp_path):
    # A small generated street (half-size KITTI camera, 64-beam LiDAR, dense props), three
    # frames a second apart, eight starts each from 2 deg / 0.1 m; edge-align fits each frame
    # jointly with the other two (joint_frames: 3, the protocol's extra_frames).
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"""
seed: 21
trials_per_frame: 8
ranges: [2deg/0.1m]
datasets:
  - {{label: sim, domain: sim, path: seq, generate: {{preset: fixture, camera: half,
      lidar: hdl64e, lidar_firings: 1000, scene_density: 3, frames: 3, frame_interval_s: 1.0}}}}
methods:
  - {{name: identity}}
  - {{name: external, label: edge-align, joint_frames: 3,
      settings: {{command: [{PYTHON}, {os.path.join(EXAMPLES, "edge_align.py")}], workers: 2,
                 timeout_s: 60}}}}
""")
    out = tmp_path / "out"
    subprocess.run([CLI, "sweep", str(spec), "--out", str(out), "--threads", "2", "--quiet"],
                   check=True)
    records = [json.loads(line) for line in (out / "records.jsonl").read_text().splitlines()]
    assert len(records) == 2 * 3 * 8
    rot0, trans0 = median_errors(records, "identity")
    rot1, trans1 = median_errors(records, "edge-align")
    print(f"identity {rot0:.2f} deg {trans0:.1f} cm; edge-align {rot1:.2f} deg {trans1:.1f} cm")
    # Sweep seeds 21, 22, 23 (this test's is 21): rotation 0.25, 0.29, 0.22 of identity's,
    # translation 0.50, 0.55, 0.58 of it (methods/external/README.md).
    assert rot1 < 0.4 * rot0
    assert trans1 < 0.7 * trans0
    assert (out / "logs" / "edge-align" / "worker-1.stderr.log").exists()
    stages = [r["stages"] for r in records if r["method"] == "edge-align"]
    assert all([s["name"] for s in st] == ["coarse", "translation", "fine"] for st in stages)
    # The worker's handshake says what ran: in every record and in the manifest.
    assert all(r["provenance"] == {"worker_method": "edge-align", "worker_version": "2.0",
                                   "worker_protocol": "1"}
               for r in records if r["method"] == "edge-align")
    assert all("provenance" not in r for r in records if r["method"] == "identity")
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["method_provenance"] == {
        "edge-align": {"worker_method": "edge-align", "worker_version": "2.0",
                       "worker_protocol": "1"}}


def test_torch_skeleton_says_it_cannot_run_here():
    p = subprocess.run([PYTHON, os.path.join(EXAMPLES, "torch_skeleton.py"), "--check"],
                       capture_output=True, text=True)
    try:
        import torch  # noqa: F401
        has_torch = True
    except ImportError:
        has_torch = False
    if has_torch:
        assert p.returncode == 0, p.stderr
    else:
        assert p.returncode == 2
        assert "PyTorch is not installed" in p.stderr


def sweep_records(folder):
    return {r["key"]: r for r in map(json.loads, (folder / "records.jsonl").read_text().splitlines())}


def test_sweep_beside_identity_and_calib_anything_resumes_shards_merges_reports(tmp_path):
    """The issue's end-to-end case: an external Python method, identity and calib-anything on
    sim and real frames; killed and resumed; sharded and merged to the same records; one
    report with the three side by side."""
    import signal
    import time
    kitti = os.path.join(SHARED, "kitti-object")
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"""
seed: 4
trials_per_frame: 2
ranges: [2deg/0.1m]
datasets:
  - {{label: sim, domain: sim, path: seq, generate: {{preset: fixture, frames: 2}}}}
  - {{label: kitti, domain: real, path: {kitti}, frames: [0]}}
methods:
  - {{name: identity}}
  - {{name: external, label: edge-align,
      settings: {{command: [{PYTHON}, {os.path.join(EXAMPLES, "edge_align.py")}], workers: 2}}}}
  - {{name: calib-anything, knows_range: true,
      settings: {{search: {{coarse_half_steps: 2, random_samples: 50, final_rotation_grid: false}}}}}}
""")
    def sweep(out, *extra, check=True):
        return subprocess.run([CLI, "sweep", str(spec), "--out", str(out), "--threads", "2",
                               "--quiet", *extra], check=check, capture_output=True, text=True)

    whole = tmp_path / "whole"
    # Kill the first run (SIGKILL, no clean-up) once some trials are recorded.
    p = subprocess.Popen([CLI, "sweep", str(spec), "--out", str(whole), "--threads", "2",
                          "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    records = whole / "records.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and p.poll() is None:
        if records.exists() and len(records.read_text().splitlines()) >= 3:
            break
        time.sleep(0.05)
    killed = p.poll() is None
    if killed:
        p.send_signal(signal.SIGKILL)
    p.wait()
    before = len(records.read_text().splitlines()) if records.exists() else 0
    sweep(whole)
    done = sweep_records(whole)
    n_expected = (2 + 1) * 2 * 3
    assert len(done) == n_expected and len(records.read_text().splitlines()) == n_expected
    assert before < n_expected or not killed
    assert all(r["ok"] for r in done.values() if r["method"] != "calib-anything"), \
        [r["failure_reason"] for r in done.values() if not r["ok"]]
    assert {(r["method"], r["domain"]) for r in done.values()} == {
        (m, d) for m in ("identity", "edge-align", "calib-anything") for d in ("sim", "real")}

    shards = [tmp_path / "s1", tmp_path / "s2"]
    sweep(shards[0], "--shard", "1/2")
    sweep(shards[1], "--shard", "2/2")
    merged = tmp_path / "merged"
    subprocess.run([CLI, "merge", *map(str, shards), "--out", str(merged)], check=True,
                   capture_output=True)
    again = sweep_records(merged)
    assert again.keys() == done.keys()
    for key, r in done.items():
        assert again[key]["ok"] == r["ok"], key
        np.testing.assert_allclose(again[key]["T_est"], r["T_est"], atol=1e-9, err_msg=key)

    report = tmp_path / "report"
    subprocess.run([CLI, "report", str(merged), "--out", str(report)], check=True,
                   capture_output=True)
    md = (report / "summary.md").read_text()
    for label in ("identity", "edge-align", "calib-anything"):
        assert label in md
    # Which external method and version ran: in the merged manifest and the report.
    manifest = json.loads((merged / "manifest.json").read_text())
    assert manifest["method_provenance"]["edge-align"]["worker_version"] == "2.0"
    html = (report / "index.html").read_text()
    assert "method edge-align" in html and "worker_method edge-align" in html


def test_calibrate_runs_an_external_method_on_one_frame(sim_sequence, tmp_path):
    # The script beside the config, named relative to it: calibrate started elsewhere finds
    # it, since the workers run in the config file's folder.
    methods = tmp_path / "methods"
    methods.mkdir()
    with open(os.path.join(EXAMPLES, "edge_align.py")) as f:
        (methods / "edge_align.py").write_text(f.read())
    config = methods / "edge-align.yaml"
    config.write_text(f"command: [{PYTHON}, edge_align.py]\n")
    out = tmp_path / "result.json"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    p = subprocess.run([CLI, "calibrate", "--method", "external", "--config", str(config),
                        "--data", sim_sequence, "--frame", "0", "--decalib", "2,0.1",
                        "--seed", "3", "--out", str(out)], capture_output=True, text=True,
                       cwd=elsewhere)
    assert p.returncode == 0, p.stderr
    assert "result" in p.stdout and "stage  fine" in p.stdout
    assert "worker_version" in p.stdout
    result = json.loads(out.read_text())
    assert result["method"] == "external"
    assert result["provenance"]["worker_method"] == "edge-align"
    # A relative cwd is the config's too.
    config.write_text(f"command: [{PYTHON}, methods/edge_align.py]\ncwd: ..\n")
    p = subprocess.run([CLI, "calibrate", "--method", "external", "--config", str(config),
                        "--data", sim_sequence, "--frame", "0", "--decalib", "2,0.1",
                        "--seed", "3"], capture_output=True, text=True, cwd=elsewhere)
    assert p.returncode == 0, p.stderr
    # A worker that cannot start is a clear error before any data is read.
    config.write_text("command: [no-such-worker-program]\n")
    p = subprocess.run([CLI, "calibrate", "--method", "external", "--config", str(config),
                        "--data", sim_sequence, "--frame", "0"], capture_output=True, text=True)
    assert p.returncode != 0 and "no-such-worker-program" in p.stderr
