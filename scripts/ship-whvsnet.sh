#!/usr/bin/env bash
# Ships a trained WHVS-Net: copies RUN/best.pt to models/whvsnet.pt and writes
# models/whvsnet.json beside it (the run's train.json = every setting and the seed, the
# validation curve from log.csv, the md5, and the EPE of the model on the regression-guard
# crop, clean and with the committed occluders, which python/tests/whvsnet_guard_test.py then
# holds it to; for a run started with
# --init, the train.json of the run it started from too, or the record of the shipped model
# it started from).
# Usage: scripts/ship-whvsnet.sh RUN_DIR [BUILD_DIR]   (BUILD_DIR default: build)
set -euo pipefail
cd "$(dirname "$0")/.."
RUN=$1
BUILD=${2:-build}
[ -f "$RUN/best.pt" ] && [ -f "$RUN/train.json" ] && [ -f "$RUN/log.csv" ] || { echo "ship-whvsnet: $RUN has no best.pt, train.json and log.csv" >&2; exit 1; }
mkdir -p models
cp "$RUN/best.pt" models/whvsnet.pt.partial
PYTHONPATH="$BUILD/python" OMP_WAIT_POLICY=passive /usr/bin/python3 - "$RUN" <<'PY'
import csv, hashlib, json, os, sys
import numpy as np
import whvs
run = sys.argv[1]
model = "models/whvsnet.pt.partial"
D = "python/tests/data/whvsnet_guard/"
l, r = whvs.read_image(D + "left.png"), whvs.read_image(D + "right.png")
gt = np.load(D + "disparity.npy").astype(np.float32)
# The crop's sea-plane disparity (least squares on the exact disparities), which the network's
# input is warped by, as whvs reconstruct warps it by the sparse fit.
rows_, cols_ = np.indices(gt.shape)
fin = np.isfinite(gt)
plane = tuple(np.linalg.lstsq(np.c_[cols_[fin], rows_[fin], np.ones(fin.sum())], gt[fin], rcond=None)[0])
d = whvs.disparity(l, r, method="whvs", model=model, min_disparity=0, threads=1, plane=plane)
inside = np.isfinite(gt) & (np.arange(gt.shape[1])[None, :] - gt >= 1)
ok = inside & np.isfinite(d)
epe = float(np.abs(d - gt)[ok].mean())
# The occlusion guard: the same crop with the committed occluders painted at DN 235
# (the grey value of whvs study occlusion) into each view.
ol, orr = whvs.read_image(D + "occluders_left.png") > 0, whvs.read_image(D + "occluders_right.png") > 0
lo, ro = l.copy(), r.copy()
lo[ol], ro[orr] = 235, 235
do = whvs.disparity(lo, ro, method="whvs", model=model, min_disparity=0, threads=1, plane=plane)
oko = inside & np.isfinite(do)
epe_occ = float(np.abs(do - gt)[oko].mean())
rows = [row for row in csv.DictReader(open(f"{run}/log.csv")) if row["val_epe"]]
# The record names no machine's folders: the data folders as DATA_DIR/NAME, the --init model
# as models/whvsnet.pt when it is the shipped one, else MODEL_DIR/NAME.
train = json.load(open(f"{run}/train.json"))
for k in ("data", "val"):
    train[k] = ["DATA_DIR/" + os.path.basename(os.path.normpath(p)) for p in train.get(k, [])]
def model_name(path):
    shipped = os.path.realpath("models/whvsnet.pt")
    return "models/whvsnet.pt" if os.path.realpath(path) == shipped else "MODEL_DIR/" + os.path.basename(path)
for d in (train, train.get("settings", {})):
    if d.get("init"):
        d["init"] = model_name(d["init"])
rec = {
    "file": "models/whvsnet.pt",
    "md5": hashlib.md5(open(model, "rb").read()).hexdigest(),
    "bytes": os.path.getsize(model),
    "made_by": "scripts/ship-whvsnet.sh RUN_DIR",
    "train": train,
    "validation": [{"step": int(x["step"]), "epe_px": float(x["val_epe"]), "bad1": float(x["val_bad1"]),
                    "far_epe_px": float(x["val_far_epe"]),
                    **({"occluded_epe_px": float(x["val_occluded_epe"])} if x.get("val_occluded_epe") else {})}
                   for x in rows],
    "best_validation_epe_px": min(float(x["val_epe"]) for x in rows),
    "guard_crop_epe_px": round(epe, 4),
    "guard_crop_occluded_epe_px": round(epe_occ, 4),
}
# A fine-tuned run (--init): record the settings of the run it started from as well.
# A model fine-tuned from a shipped model (--init models/whvsnet.pt): keep that model's whole
# record (its own training and what it started from), so the lineage back to the first run
# stays in one file.
init = json.load(open(f"{run}/train.json")).get("init")
if init and os.path.exists(os.path.join(os.path.dirname(init), "train.json")):
    rec["init_train"] = json.load(open(os.path.join(os.path.dirname(init), "train.json")))
elif init and os.path.exists(os.path.splitext(init)[0] + ".json"):
    rec["init_model"] = json.load(open(os.path.splitext(init)[0] + ".json"))
json.dump(rec, open("models/whvsnet.json.partial", "w"), indent=1)
print(f"guard crop EPE {epe:.4f} px, occluded {epe_occ:.4f} px; best validation EPE {rec['best_validation_epe_px']:.4f} px; md5 {rec['md5']}")
PY
mv models/whvsnet.pt.partial models/whvsnet.pt
mv models/whvsnet.json.partial models/whvsnet.json
