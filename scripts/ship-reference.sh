#!/usr/bin/env bash
# Ships the ladders that scripts/train-reference.sh trained into weights/ (issue #20): exports
# each in fp16, measures it on the held-out sets through the validator
# (validate/specs/reference-heldout.yaml) and registers it in weights/manifest.json with the
# commands, seeds and held-out figures in its info object.
#
#   scripts/ship-reference.sh [WORK_DIR] [METHOD...]   (default: out/ref, as train-reference.sh;
#                                                       lccnet and regnet, the ladders shipped)
#
# Figures: per method, the median final and initial errors on the pooled held-out sim sets
# (canyon 5001, suburban 5002: scene presets no training used), on street 5003 (the training
# scene preset, a new seed) and on the real KITTI frames, and their ratio with a 95% bootstrap interval (2000 resamples of the
# trials, seed 1). Rotation is the geodesic angle of the error transform E; translation is the
# papers' metric, |t(E)| (metrics_version 2, validate/README.md).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
work="${1:-$root/out/ref}"
shift || true
bin="${CALIBENCH:-$root/build/bin/calibench}"
methods=("$@")
[ ${#methods[@]} -eq 0 ] && methods=(lccnet regnet)
sweep="$work/sweeps/reference-heldout"

# 1. Export into weights/ and register (first without figures: the sweep runs the registered
#    ladders, as a user's sweep does).
for m in "${methods[@]}"; do
  "$bin" export-weights "$work/train/$m/ladder.json" --precision fp16 --out "$root/weights/$m" \
    --register "$m"
done
# The budget (issue #20) is for git: every weights/ blob already in the history, plus the files
# this export adds to it. Over 48 MB, stop before anything is measured or committed.
python3 - "$root" <<'EOF'
import os, subprocess, sys
root = sys.argv[1]
def git(*args, stdin=None):
    return subprocess.run(["git", "-C", root, *args], check=True, capture_output=True, text=True,
                          input=stdin).stdout
sizes = {}
objects = git("rev-list", "--objects", "--all", "--", "weights")
for line in git("cat-file", "--batch-check=%(objectname) %(objecttype) %(objectsize) %(rest)",
                stdin=objects).splitlines():
    name, kind, size = line.split()[:3]
    if kind == "blob":
        sizes[name] = int(size)
new = 0
for folder, _, files in os.walk(os.path.join(root, "weights")):
    for f in files:
        path = os.path.join(folder, f)
        if git("hash-object", path).strip() not in sizes:
            new += os.path.getsize(path)
old = sum(sizes.values())
print(f"weights in git: {old / 1e6:.1f} MB in the history + {new / 1e6:.1f} MB new = "
      f"{(old + new) / 1e6:.1f} MB of the 48 MB budget")
if old + new > 48_000_000:
    sys.exit("ship-reference.sh: over the 48 MB budget for weights in git; nothing is shipped "
             "(git checkout -- weights restores the folder)")
EOF
# 2. The held-out sweep (resumable; a stale one from other weights is started again).
weights_hash="$(cat "$root"/weights/*/*.pt | sha256sum | cut -c1-16)"
if [ -d "$sweep" ] && [ "$(cat "$sweep/.weights" 2>/dev/null)" != "$weights_hash" ]; then
  rm -rf "$sweep"
fi
mkdir -p "$sweep"
echo "$weights_hash" > "$sweep/.weights"
CALIBENCH_WEIGHTS="$root/weights" "$bin" sweep "$root/validate/specs/reference-heldout.yaml" \
  --out "$sweep"
# 3. Figures and provenance into each method's info, then register again with them.
for m in "${methods[@]}"; do
  python3 - "$sweep/records.jsonl" "$m" "$work/train/$m" "$work/info-$m.json" <<'EOF'
import json, os, random, statistics, sys
records, method, train_dir, out = sys.argv[1:5]
rows = [json.loads(l) for l in open(records) if l.strip()]
HELDOUT = ("sim-canyon-5001", "sim-suburban-5002")  # scene presets no training used
def figures(label, datasets):
    every = [r for r in rows if r["method"] == label and r["dataset"] in datasets]
    rs = [r for r in every if r["ok"]]  # as `calibench summarize`: failures counted apart
    if not rs:
        return None
    def ratio(sample, key, init):
        return statistics.median(r[key] for r in sample) / statistics.median(r[init] for r in sample)
    rng = random.Random(1)
    out = {"n": len(every), "failed": len(every) - len(rs)}
    for name, key, init in (("rot_deg", "rot_err_deg", "init_rot_err_deg"),
                            ("trans_cm", "trans_err_cm", "init_trans_err_cm")):
        boot = sorted(ratio([rng.choice(rs) for _ in rs], key, init) for _ in range(2000))
        out[name] = {"median_final": round(statistics.median(r[key] for r in rs), 3),
                     "median_initial": round(statistics.median(r[init] for r in rs), 3),
                     "ratio": round(ratio(rs, key, init), 3),
                     "ratio_ci95": [round(boot[49], 3), round(boot[1949], 3)]}
    return out
stages = []
k = 0
while os.path.exists(f"{train_dir}/stage{k + 1}.pt.json"):  # the ladder's stages, in order
    k += 1
    meta = json.load(open(f"{train_dir}/stage{k}.pt.json"))
    stages.append({"stage": k, "range": meta["range"], "epochs": meta["epochs_done"],
                   "seed": meta["seed"], "settings": meta.get("settings", {}),
                   "validation_final": meta.get("final_errors")})
info = {
    "commands": ["scripts/train-reference.sh out/ref " + method,
                 "scripts/ship-reference.sh out/ref " + method],
    "seeds": {"training_data": "1001-1096 (street, kitti-randomized, 16 frames each)",
              "validation": "3001 (street, 24 frames)",
              "heldout": "5001 (canyon), 5002 (suburban): the pooled figures; 5003 (street): "
                         "street_new_seed; 16 frames each",
              "stages": [s["seed"] for s in stages], "sweep": 2026},
    "stages": stages,
    "heldout": {"spec": "validate/specs/reference-heldout.yaml", "range": "20deg/1.5m",
                "protocol": "uniform", "metrics_version": 2,
                "sim": figures(method, HELDOUT),
                "street_new_seed": figures(method, ("sim-street-5003",)),
                "real_kitti_object": figures(method, ("kitti-object",)),
                "stage1_alone_sim": figures(method + "-stage1", HELDOUT),
                "identity_sim": figures("identity", HELDOUT),
                "fp32_sim": figures(method + "-fp32", HELDOUT)},
}
json.dump(info, open(out, "w"), indent=1)
h = info["heldout"]
print(f"{method}: held-out sim rot {h['sim']['rot_deg']['ratio']}x trans {h['sim']['trans_cm']['ratio']}x;"
      f" real rot {h['real_kitti_object']['rot_deg']['ratio']}x trans {h['real_kitti_object']['trans_cm']['ratio']}x")
EOF
  "$bin" export-weights "$work/train/$m/ladder.json" --precision fp16 --out "$root/weights/$m" \
    --register "$m" --info "$work/info-$m.json" >/dev/null
done
du -sh "$root/weights"
