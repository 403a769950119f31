#!/usr/bin/env python3
"""Sim-to-real ratio of a method from sweep records (issue #27): the real median error over the
sim median error, with a percentile bootstrap 95% CI (sim and real resampled independently),
for rotation (deg) and translation (cm), and the difference of two methods' ratios when two
sweeps are given.

    scripts/sim-to-real-ratio.py SWEEP_DIR:METHOD [SWEEP_DIR:METHOD] [--reps 4000] [--seed 27]
                                 [--by-frame]
    scripts/sim-to-real-ratio.py --self-test

By default the bootstrap resamples trials. Trials of one frame share that frame's scene and are
not independent, so with few frames (the three shared KITTI frames) the trial bootstrap is too
narrow; --by-frame resamples frames (dataset and frame), each with all of its trials (a cluster
bootstrap), which is the honest interval when the frames are the unit that varies.
"""
import argparse
import json
import random
import statistics
import sys


def load(arg):
    """(arg, sim, real): each side {"rot": [[trial errors of a frame], ...], "tr": [...]}."""
    folder, method = arg.rsplit(":", 1)
    frames = {"sim": {}, "real": {}}
    path = folder + "/records.jsonl"
    try:
        f = open(path)
    except OSError as e:
        raise SystemExit(f"{path}: cannot read the sweep's records ({e.strerror})")
    with f:
        for n, line in enumerate(f, 1):
            try:
                r = json.loads(line)
            except json.JSONDecodeError as e:
                raise SystemExit(f"{path}:{n}: not a JSON record ({e.msg})")
            if r.get("method") != method and r.get("label", r.get("method")) != method:
                continue
            if not r.get("ok", False):
                continue
            side = "sim" if r["domain"] == "sim" else "real"
            key = (r.get("dataset", ""), r.get("frame", r.get("frame_index", "")))
            cell = frames[side].setdefault(key, {"rot": [], "tr": []})
            cell["rot"].append(r["rot_err_deg"])
            cell["tr"].append(r["trans_err_cm"])
    if not frames["sim"] or not frames["real"]:
        raise SystemExit(f"{arg}: no sim or no real records for method '{method}'")

    def by_metric(cells):
        return {m: [c[m] for c in cells.values()] for m in ("rot", "tr")}

    return arg, by_metric(frames["sim"]), by_metric(frames["real"])


def flat(groups):
    return [x for g in groups for x in g]


def ratio(sim, real):
    return statistics.median(real) / statistics.median(sim)


def resample(rng, groups, by_frame):
    if by_frame:
        return flat(groups[rng.randrange(len(groups))] for _ in groups)
    xs = flat(groups)
    return [xs[rng.randrange(len(xs))] for _ in xs]


def interval(draws, reps):
    return draws[int(0.025 * reps)], draws[int(0.975 * reps) - 1]


def analyse(runs, reps, seed, by_frame):
    """{metric: ([(name, median sim, median real, n sim, n real, ratio, lo, hi)], diff or None)}"""
    rng = random.Random(seed)
    out = {}
    for metric in ("rot", "tr"):
        rows, draws = [], []
        for name, sim, real in runs:
            b = sorted(ratio(resample(rng, sim[metric], by_frame),
                             resample(rng, real[metric], by_frame)) for _ in range(reps))
            draws.append(b)
            s, r = flat(sim[metric]), flat(real[metric])
            rows.append((name, statistics.median(s), statistics.median(r), len(s), len(r),
                         ratio(s, r)) + interval(b, reps))
        diff = None
        if len(runs) == 2:
            # Independent bootstrap draws of the two ratios: CI of their difference.
            d = sorted(x - y for x, y in zip(draws[1], random.Random(seed + 1).sample(draws[0], reps)))
            diff = (rows[1][5] - rows[0][5],) + interval(d, reps)
        out[metric] = (rows, diff)
    return out


def self_test():
    # Real errors exactly twice the sim errors, frame by frame: the ratio is 2 and every
    # bootstrap interval holds it.
    rng = random.Random(1)
    sim = [[rng.uniform(1, 3) for _ in range(8)] for _ in range(6)]
    real = [[2 * x for x in g] for g in sim]
    runs = [("a", {"rot": sim, "tr": sim}, {"rot": real, "tr": real})]
    for by_frame in (False, True):
        rows, diff = analyse(runs, 400, 3, by_frame)["rot"]
        _, _, _, ns, nr, r, lo, hi = rows[0]
        assert abs(r - 2) < 1e-12 and ns == nr == 48 and diff is None, rows
        assert lo <= 2 <= hi, (by_frame, lo, hi)
    # Frames that differ from one another (5 real frames at 1 to 4, tight within each):
    # resampling frames gives a wider interval than resampling trials.
    sim = [[1.0 + 0.01 * i for i in range(8)] for _ in range(30)]
    real = [[c + 0.01 * i for i in range(16)] for c in (1.0, 1.5, 2.0, 3.0, 4.0)]
    runs = [("b", {"rot": sim, "tr": sim}, {"rot": real, "tr": real})]
    width = {}
    for by_frame in (False, True):
        rows, _ = analyse(runs, 1000, 5, by_frame)["rot"]
        width[by_frame] = rows[0][7] - rows[0][6]
    assert width[True] > 1.5 * width[False], width
    # Two runs with the same data: the difference is 0 and its interval holds 0.
    runs = [("c", {"rot": sim, "tr": sim}, {"rot": real, "tr": real})] * 2
    _, diff = analyse(runs, 1000, 7, False)["tr"]
    assert diff[0] == 0 and diff[1] <= 0 <= diff[2], diff
    print("sim-to-real-ratio self-test: ok")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("runs", nargs="*")
    p.add_argument("--reps", type=int, default=4000)
    p.add_argument("--seed", type=int, default=27)
    p.add_argument("--by-frame", action="store_true",
                   help="resample frames with all their trials, not trials")
    p.add_argument("--self-test", action="store_true")
    a = p.parse_args()
    if a.self_test:
        self_test()
        return
    if not 1 <= len(a.runs) <= 2:
        p.error("give one or two SWEEP_DIR:METHOD")
    runs = [load(r) for r in a.runs]
    print(f"bootstrap: {a.reps} resamples of {'frames' if a.by_frame else 'trials'}, seed {a.seed}")
    for metric, unit in (("rot", "deg"), ("tr", "cm")):
        rows, diff = analyse(runs, a.reps, a.seed, a.by_frame)[metric]
        for name, ms, mr, ns, nr, r, lo, hi in rows:
            print(f"{name:40s} {metric:3s} median sim {ms:8.3f} {unit}  real {mr:8.3f} {unit}"
                  f"  (n {ns}/{nr})  ratio {r:.3f} [{lo:.3f}, {hi:.3f}]")
        if diff:
            print(f"{'difference (second - first)':40s} {metric:3s} {diff[0]:+.3f}"
                  f" [{diff[1]:+.3f}, {diff[2]:+.3f}]")


if __name__ == "__main__":
    sys.exit(main())
