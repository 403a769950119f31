#!/usr/bin/env python3
"""Sim-to-real ratio of a method from sweep records (issue #27): the real median error over the
sim median error, with a percentile bootstrap 95% CI (sim and real trials resampled
independently), for rotation (deg) and translation (cm), and the difference of two methods'
ratios when two sweeps are given.

    scripts/sim-to-real-ratio.py SWEEP_DIR:METHOD [SWEEP_DIR:METHOD] [--reps 4000] [--seed 27]
"""
import argparse
import json
import random
import statistics


def load(arg):
    folder, method = arg.rsplit(":", 1)
    sim, real = {"rot": [], "tr": []}, {"rot": [], "tr": []}
    with open(folder + "/records.jsonl") as f:
        for line in f:
            r = json.loads(line)
            if r.get("method") != method and r.get("label", r.get("method")) != method:
                continue
            if not r.get("ok", False):
                continue
            side = sim if r["domain"] == "sim" else real
            side["rot"].append(r["rot_err_deg"])
            side["tr"].append(r["trans_err_cm"])
    if not sim["rot"] or not real["rot"]:
        raise SystemExit(f"{arg}: no sim or no real records for method '{method}'")
    return arg, sim, real


def ratio(sim, real):
    return statistics.median(real) / statistics.median(sim)


def boot(rng, xs):
    return [xs[rng.randrange(len(xs))] for _ in xs]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("runs", nargs="+")
    p.add_argument("--reps", type=int, default=4000)
    p.add_argument("--seed", type=int, default=27)
    a = p.parse_args()
    runs = [load(r) for r in a.runs]
    rng = random.Random(a.seed)
    for metric, unit in (("rot", "deg"), ("tr", "cm")):
        draws = []
        for name, sim, real in runs:
            b = sorted(ratio(boot(rng, sim[metric]), boot(rng, real[metric])) for _ in range(a.reps))
            draws.append(b)
            lo, hi = b[int(0.025 * a.reps)], b[int(0.975 * a.reps) - 1]
            print(f"{name:40s} {metric:3s} median sim {statistics.median(sim[metric]):8.3f} {unit}"
                  f"  real {statistics.median(real[metric]):8.3f} {unit}  (n {len(sim[metric])}/"
                  f"{len(real[metric])})  ratio {ratio(sim[metric], real[metric]):.3f}"
                  f" [{lo:.3f}, {hi:.3f}]")
        if len(runs) == 2:
            # Independent bootstrap draws of the two ratios: CI of their difference.
            d = sorted(x - y for x, y in zip(draws[1], random.Random(a.seed + 1).sample(draws[0], a.reps)))
            (_, s0, r0), (_, s1, r1) = runs
            print(f"{'difference (second - first)':40s} {metric:3s} "
                  f"{ratio(s1[metric], r1[metric]) - ratio(s0[metric], r0[metric]):+.3f}"
                  f" [{d[int(0.025 * a.reps)]:+.3f}, {d[int(0.975 * a.reps) - 1]:+.3f}]")


if __name__ == "__main__":
    main()
