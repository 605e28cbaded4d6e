"""Train the oil segmenter for colour photos and export it to ONNX (``make train-detector``).

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python scripts/train_detector.py   # about 20 min of one core

Data: the OilSpillNet training split in ``../shared/data/images/aerial-oilspillnet-train`` (read in
place, never copied; see ../shared/data/SOURCES.md). Its 87 real photos are cut, by a seeded draw of
groups, into a validation set (about a quarter) and a training set; the two known duplicate pairs
(29/65 and 52/55) are groups, so each stays on one side. The 71 AI-generated images (Adobe Firefly
mark) never enter the validation cut. The 25 test photos (``aerial-oilspillnet``) are not read here
at all: the benchmark and the tests score them after the fact.

Decisions, each on the validation cut alone, each pair of runs with the same seed and steps:

1. design A with and without the AI-generated images: the better data goes on;
2. designs B and C on that data against A; the best one is trained for ``--steps``.

Probes (``--probe B,B-lovasz,...``, :data:`PROBES`): one change each from B, trained for
``--compare-steps`` on the real + AI data with the same seed and scored on the validation cut (input
channels Lab / Lab + local texture, the Lovasz hinge in place of soft Dice, real photos drawn more
often, a 224 px input and crop), logged to ``out/segmenter_probes.json``; ``--design NAME`` then trains that
design for ``--steps`` without redoing the comparisons, and its card records the earlier comparisons
and the probes.

Designs (:data:`DESIGNS`), compact U-Nets (:class:`UNet`: two 3x3 conv + BN + ReLU per encoder
level, max pooling, 2x2 transposed convolutions, one conv per decoder level, skip connections, a
1x1 head giving a logit): A 12-24-48-64 (3 poolings, 128 px crops), B 12-24-48-64-96 (one more
pooling for a wider context, 160 px crops), C 16-32-64-128 (wider layers). Trained from scratch (no
pretrained weights) with BCE + soft Dice, AdamW and a one-cycle learning rate, batch 8, on crops of
augmented images: horizontal flips, random crops of 50-100 % of the side with aspect jitter (scale),
hue / saturation / brightness / contrast / gamma jitter, blur, sensor noise and sun glint (saturated
specks and a glitter patch that are not oil). Inference runs through
:mod:`groundstation.perception.segmenter` (OpenCV DNN) at a long side of 160 px; the input blob is
made by that module's :func:`to_blob`, here too.

Pixel classifier (``--pixel-model``, after the U-Net): scikit-learn's gradient-boosted trees
(:data:`PIXEL_MODEL`) on :func:`groundstation.perception.pixels.features` of the grid pixels of
each training image (every 4th pixel each way, 4,096 of a 256 px photo; AI-generated ones weighted 0.5), exported by skl2onnx to
``models/oil_pixels.onnx``; the blend with the shipped U-Net (weight and probability cut, grid
:data:`BLEND_GRID`) is chosen on the validation cut and written to the U-Net's card as ``blend``,
beside every blend scored.

Writes ``groundstation/perception/models/oil_segmenter.onnx`` and its card ``oil_segmenter.json``
(data file hashes, seed, steps, validation IoU beside plain Otsu on the same cut, whether the AI
images were used, the date), ``docs/img/segmenter_training.png`` (loss and validation IoU of every
run) and ``docs/img/segmenter_validation.jpg`` (validation photos: photo, truth, mask found). One thread, seeded: the same
command gives the same weights on the same machine and torch build.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from torch import nn  # noqa: E402
from torch.nn import functional as F  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from groundstation.perception.detect import otsu_baseline_mask  # noqa: E402
from groundstation.perception.segmenter import DEFAULT_LONG_SIDE, FEATURES, features, to_blob  # noqa: E402

SHARED = Path(os.environ.get("GROUNDSTATION_SHARED", ROOT.parent / "shared"))
TRAIN_DIR = SHARED / "data" / "images" / "aerial-oilspillnet-train"
MODEL = ROOT / "groundstation" / "perception" / "models" / "oil_segmenter.onnx"
FIGURE = ROOT / "docs" / "img" / "segmenter_training.png"
#: Images carrying the Adobe Firefly mark (SOURCES.md): 3-12 and 115-181 except these six.
AI_IMAGES = frozenset(range(3, 13)) | (frozenset(range(115, 182)) - {116, 127, 138, 149, 160, 171})
#: The same photo twice in the training split (SOURCES.md): each pair stays on one side of the cut.
DUPLICATES = ((29, 65), (52, 55))
#: The designs scored on the validation cut: channels per level (len - 1 poolings) and training crop.
DESIGNS = {"A": {"channels": (12, 24, 48, 64), "crop": 128, "min_crop": 0.5},
           "B": {"channels": (12, 24, 48, 64, 96), "crop": 160, "min_crop": 0.6},
           "C": {"channels": (16, 32, 64, 128), "crop": 128, "min_crop": 0.5}}
#: Probes on design B (``--probe``): one change each from B (or a mix of the ones that helped). Keys beyond
#: B's: ``features`` (segmenter.FEATURES), ``long_side`` (inference; the crop matches it), ``loss``
#: (``bce_dice`` or ``bce_lovasz``), ``real_weight`` (chance that a sample is drawn from the real photos).
_B = DESIGNS["B"]
PROBES = {"B-lab": {**_B, "features": "bgr+lab"},
          "B-labtex": {**_B, "features": "bgr+lab+tex"},
          "B-lovasz": {**_B, "loss": "bce_lovasz"},
          "B-real75": {**_B, "real_weight": 0.75},
          "B-224": {**_B, "long_side": 224, "crop": 224}}
DESIGNS.update(PROBES)
#: The pixel classifier's trees (scikit-learn HistGradientBoostingClassifier) and the pixels it learns from.
PIXEL_MODEL = {"max_iter": 100, "learning_rate": 0.24, "max_leaf_nodes": 31, "l2_regularization": 1.0}
AI_PIXEL_WEIGHT = 0.5
#: Blends scored on the validation cut: (weight of the trees, probability cut); the trees alone at 0.4-0.5.
BLEND_GRID = tuple((w, t) for w in (0.5, 0.6, 0.7, 1.0) for t in (0.4, 0.45, 0.5))


@dataclass(frozen=True)
class Pair:
    n: int
    image: np.ndarray  # BGR uint8
    mask: np.ndarray  # bool
    ai: bool
    hashes: tuple[str, str]  # sha256 of the image and mask files


def load_pairs(folder: Path = TRAIN_DIR) -> list[Pair]:
    if not (folder / "images").is_dir():
        raise SystemExit(f"training data not found: {folder}/images (the shared data folder is ../shared)")
    pairs = []
    for path in sorted((folder / "images").glob("image_*.jpg"), key=lambda p: int(p.stem.split("_")[1])):
        n = int(path.stem.split("_")[1])
        mask_path = folder / "masks" / f"mask_{n}.png"
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)  # decodes by content (five .jpg are PNG), RGBA -> BGR
        mask = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE)
        if image is None or mask is None or image.shape[:2] != mask.shape[:2]:
            raise SystemExit(f"cannot read the pair {path.name} / {mask_path.name}")
        hashes = tuple(hashlib.sha256(p.read_bytes()).hexdigest() for p in (path, mask_path))
        pairs.append(Pair(n, image, mask > 127, n in AI_IMAGES, hashes))  # type: ignore[arg-type]
    return pairs


def validation_cut(pairs: list[Pair], seed: int, fraction: float = 0.25) -> tuple[list[Pair], list[Pair]]:
    """(train, validation): validation = about ``fraction`` of the real photos, drawn by group."""
    group_of = {n: min(g) for g in DUPLICATES for n in g}
    real = [p for p in pairs if not p.ai]
    groups = sorted({group_of.get(p.n, p.n) for p in real})
    order = np.random.default_rng(seed).permutation(len(groups))
    target, chosen, count = round(fraction * len(real)), set(), 0
    sizes = {g: sum(group_of.get(p.n, p.n) == g for p in real) for g in groups}
    for i in order:
        if count >= target:
            break
        chosen.add(groups[i])
        count += sizes[groups[i]]
    val = [p for p in real if group_of.get(p.n, p.n) in chosen]
    train = [p for p in pairs if p not in val]
    return train, val


# ----------------------------------------------------------------------------------------- augmentation
def augment(image: np.ndarray, mask: np.ndarray, rng: np.random.Generator, crop: int = 128,
            min_crop: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A crop x crop training sample (BGR uint8, mask float32) drawn from one pair."""
    h, w = mask.shape
    side = rng.uniform(min_crop, 1.0) * min(h, w)
    aspect = math.exp(rng.uniform(-0.25, 0.25))
    ch, cw = min(h, int(side / math.sqrt(aspect))), min(w, int(side * math.sqrt(aspect)))
    y0, x0 = rng.integers(0, h - ch + 1), rng.integers(0, w - cw + 1)
    img = cv2.resize(image[y0:y0 + ch, x0:x0 + cw], (crop, crop), interpolation=cv2.INTER_AREA)
    m = cv2.resize(mask[y0:y0 + ch, x0:x0 + cw].astype(np.float32), (crop, crop), interpolation=cv2.INTER_AREA)
    if rng.random() < 0.5:
        img, m = img[:, ::-1], m[:, ::-1]
    hsv = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_BGR2HSV).astype(np.float32)
    hsv[..., 0] = (hsv[..., 0] + rng.uniform(-8, 8)) % 180
    hsv[..., 1] *= rng.uniform(0.7, 1.3)
    img_f = cv2.cvtColor(np.clip(hsv, 0, 255).astype(np.uint8), cv2.COLOR_HSV2BGR).astype(np.float32) / 255.0
    img_f = (img_f - img_f.mean()) * rng.uniform(0.75, 1.3) + img_f.mean() * rng.uniform(0.7, 1.3)
    img_f = np.clip(img_f, 0, 1) ** math.exp(rng.uniform(-0.3, 0.3))
    if rng.random() < 0.3:
        img_f = cv2.GaussianBlur(img_f, (0, 0), rng.uniform(0.5, 1.6))
    if rng.random() < 0.3:
        _glint(img_f, rng)
    if rng.random() < 0.3:
        img_f = img_f + rng.normal(0, rng.uniform(0.005, 0.025), img_f.shape).astype(np.float32)
    return (np.clip(img_f, 0, 1) * 255).astype(np.uint8), m


def _glint(img: np.ndarray, rng: np.random.Generator) -> None:
    """Sun glint, in place: a soft glitter patch with saturated specks (not oil: the mask is unchanged)."""
    h, w = img.shape[:2]
    cy, cx, r = rng.uniform(0, h), rng.uniform(0, w), rng.uniform(0.1, 0.35) * w
    yy, xx = np.mgrid[0:h, 0:w]
    patch = np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * r * r)).astype(np.float32)
    img += (rng.uniform(0.1, 0.4) * patch)[..., None]
    specks = (rng.random((h, w)) < 0.02 * patch).astype(np.float32)
    img += cv2.GaussianBlur(specks, (0, 0), 0.7)[..., None] * 4.0


# ------------------------------------------------------------------------------------------------ net
def _cbr(i: int, o: int) -> list[nn.Module]:
    return [nn.Conv2d(i, o, 3, padding=1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True)]


class UNet(nn.Module):
    """Compact U-Net: one level per channel count (two 3x3 conv + BN + ReLU), max pooling between
    levels, 2x2 transposed convolutions up, one conv per decoder level, skip connections, a 1x1 head."""

    def __init__(self, c: tuple[int, ...], inputs: int = 3) -> None:
        super().__init__()
        self.enc = nn.ModuleList(nn.Sequential(*_cbr(i, o), *_cbr(o, o)) for i, o in zip((inputs, *c[:-1]), c))
        self.up = nn.ModuleList(nn.ConvTranspose2d(c[k + 1], c[k], 2, 2) for k in range(len(c) - 1))
        self.dec = nn.ModuleList(nn.Sequential(*_cbr(2 * c[k], c[k])) for k in range(len(c) - 1))
        self.head = nn.Conv2d(c[0], 1, 1)
        self.pool = nn.MaxPool2d(2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for k, level in enumerate(self.enc):
            x = level(x if k == 0 else self.pool(x))
            skips.append(x)
        x = skips.pop()
        for k in reversed(range(len(self.dec))):
            x = self.dec[k](torch.cat([self.up[k](x), skips[k]], 1))
        return self.head(x)


def loss_fn(logit: torch.Tensor, target: torch.Tensor, kind: str = "bce_dice") -> torch.Tensor:
    """BCE plus, per sample, soft Dice (``bce_dice``) or the Lovasz hinge (``bce_lovasz``: a convex
    surrogate of 1 - IoU, Berman et al. 2018, on the mask binarised at 0.5)."""
    bce = F.binary_cross_entropy_with_logits(logit, target)
    if kind == "bce_lovasz":
        return bce + torch.stack([_lovasz_hinge(lg.flatten(), (t.flatten() > 0.5).float())
                                  for lg, t in zip(logit, target)]).mean()
    prob = torch.sigmoid(logit)
    inter = (prob * target).sum((1, 2, 3))
    dice = 1 - (2 * inter + 1) / (prob.sum((1, 2, 3)) + target.sum((1, 2, 3)) + 1)
    return bce + dice.mean()


def _lovasz_hinge(logit: torch.Tensor, label: torch.Tensor) -> torch.Tensor:
    errors = 1.0 - logit * (2.0 * label - 1.0)
    errors_sorted, perm = torch.sort(errors, descending=True)
    gt = label[perm]
    total = gt.sum()
    jaccard = 1.0 - (total - gt.cumsum(0)) / (total + (1.0 - gt).cumsum(0))
    grad = torch.cat([jaccard[:1], jaccard[1:] - jaccard[:-1]])
    return torch.dot(F.relu(errors_sorted), grad)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


@torch.no_grad()
def evaluate(model: UNet, pairs: list[Pair], long_side: int = DEFAULT_LONG_SIDE, kind: str = "bgr") -> list[float]:
    """Per-pair IoU at the image's own size: logit upsampled, > 0 (probability 0.5), as the segmenter does."""
    model.eval()
    out = []
    multiple = 2 ** (len(model.enc) - 1)
    for p in pairs:
        logit = model(torch.from_numpy(to_blob(p.image, long_side, multiple, kind)))[0, 0].numpy()
        full = cv2.resize(logit, (p.mask.shape[1], p.mask.shape[0]), interpolation=cv2.INTER_LINEAR)
        out.append(iou(full > 0, p.mask))
    model.train()
    return out


def train(train_set: list[Pair], val: list[Pair], steps: int, seed: int, design: str = "A", batch: int = 8,
          lr: float = 3e-3, every: int = 100, label: str = "") -> tuple[UNet, list[tuple[int, float, float]]]:
    """Train from scratch; history of (step, mean training loss since the last point, validation IoU)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    d = DESIGNS[design]
    kind, long_side, loss_kind = d.get("features", "bgr"), d.get("long_side", DEFAULT_LONG_SIDE), d.get("loss", "bce_dice")
    model = UNet(d["channels"], FEATURES[kind])
    real = [i for i, p in enumerate(train_set) if not p.ai]
    ai = [i for i, p in enumerate(train_set) if p.ai]
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    history, running, t0 = [], [], time.perf_counter()
    for step in range(1, steps + 1):
        if "real_weight" in d and ai:  # real photos drawn with this chance, then one uniformly among them
            pick_real = rng.random(batch) < d["real_weight"]
            idx = np.where(pick_real, np.asarray(real)[rng.integers(0, len(real), batch)],
                           np.asarray(ai)[rng.integers(0, len(ai), batch)])
        else:
            idx = rng.integers(0, len(train_set), batch)
        samples = [augment(train_set[i].image, train_set[i].mask, rng, d["crop"], d["min_crop"]) for i in idx]
        x = torch.from_numpy(np.stack([features(s[0], kind).transpose(2, 0, 1) for s in samples]))
        y = torch.from_numpy(np.stack([s[1][None] for s in samples]))
        opt.zero_grad()
        loss = loss_fn(model(x), y, loss_kind)
        loss.backward()
        opt.step()
        sched.step()
        running.append(loss.item())
        if step % every == 0 or step == steps:
            v = float(np.mean(evaluate(model, val, long_side, kind)))
            history.append((step, float(np.mean(running)), v))
            running = []
            print(f"[{label}] step {step}/{steps} loss {history[-1][1]:.3f} val IoU {v:.3f} "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    model.eval()
    return model, history


def export(model: UNet, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    dummy = torch.from_numpy(np.zeros((1, model.enc[0][0].in_channels, 128, 160), np.float32))
    torch.onnx.export(model, dummy, str(path), input_names=["image"], output_names=["logit"], opset_version=17,
                      dynamo=False, dynamic_axes={"image": {2: "rows", 3: "cols"}, "logit": {2: "rows", 3: "cols"}})


def _loaded(path: Path, design: str):  # noqa: ANN202 (a segmenter.Segmenter)
    """The exported file through OpenCV, set up as its card (not written yet) will say."""
    from groundstation.perception import segmenter

    d = DESIGNS[design]
    seg = segmenter.load.__wrapped__(path)  # not the cache: this file was just written
    seg.multiple, seg.long_side = 2 ** (len(d["channels"]) - 1), d.get("long_side", DEFAULT_LONG_SIDE)
    seg.kind = d.get("features", "bgr")
    return seg.network_alone()  # an older card beside it may name a blend


def opencv_ious(path: Path, pairs: list[Pair], design: str) -> list[float]:
    """The exported file, read back through OpenCV as the ground station runs it."""
    from groundstation.perception import segmenter

    seg = _loaded(path, design)
    return [iou(segmenter.segment(p.image, seg) > 0, p.mask) for p in pairs]


def figure(runs: dict[str, list[tuple[int, float, float]]], otsu: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    for name, hist in runs.items():
        steps = [h[0] for h in hist]
        a.plot(steps, [h[1] for h in hist], label=name)
        b.plot(steps, [h[2] for h in hist], label=name)
    b.axhline(otsu, color="grey", ls="--", label=f"plain Otsu {otsu:.2f}")
    a.set(xlabel="step (batch of 8)", ylabel="training loss (BCE + Dice or Lovasz)", title="training")
    b.set(xlabel="step (batch of 8)", ylabel="mean IoU", title="validation cut (real photos)", ylim=(0, 1))
    a.legend(fontsize=7)
    b.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)


def examples(path: Path, pairs: list[Pair], model_path: Path, design: str, n: int = 8) -> None:
    """Photo / truth / segmenter's mask of the first ``n`` validation images, one column each."""
    from groundstation.perception import segmenter

    seg = _loaded(model_path, design)
    columns = []
    for p in pairs[:n]:
        found = segmenter.segment(p.image, seg) > 0
        tiles = [p.image, np.where(p.mask[..., None], 255, 0).astype(np.uint8).repeat(3, 2),
                 np.where(found[..., None], (0, 0, 255), p.image // 3).astype(np.uint8)]
        columns.append(np.vstack([cv2.resize(t, (128, 128), interpolation=cv2.INTER_AREA) for t in tiles]))
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.hstack(columns), [cv2.IMWRITE_JPEG_QUALITY, 85])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--compare-steps", type=int, default=400, help="steps of each of the two short runs (with / "
                    "without the AI-generated images)")
    ap.add_argument("--steps", type=int, default=1600, help="steps of the final run")
    ap.add_argument("--model", type=Path, default=MODEL)
    ap.add_argument("--figure", type=Path, default=FIGURE)
    ap.add_argument("--probe", default="", help="comma-separated designs (e.g. B,B-lab) to train for --compare-steps "
                    "on the real + AI data and score on the validation cut, appended to --probe-log; nothing exported")
    ap.add_argument("--design", default="", help="skip the comparisons: train this design (on the real + AI data) "
                    "for --steps; the card records the earlier comparisons (this card's) and --probe-log's probes")
    ap.add_argument("--probe-log", type=Path, default=ROOT / "out" / "segmenter_probes.json")
    ap.add_argument("--pixel-model", action="store_true", help="train only the pixel classifier (trees) and choose "
                    "its blend with the U-Net at --model on the validation cut; writes oil_pixels.onnx and the "
                    "card's blend")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    t_start = time.perf_counter()
    pairs = load_pairs()
    train_all, val = validation_cut(pairs, args.seed)
    train_real = [p for p in train_all if not p.ai]
    otsu = [iou(otsu_baseline_mask(p.image) > 0, p.mask) for p in val]
    print(f"{len(pairs)} pairs ({sum(p.ai for p in pairs)} AI-generated); validation cut {len(val)} real photos "
          f"{[p.n for p in val]}; training {len(train_real)} real + {len(train_all) - len(train_real)} AI; "
          f"plain Otsu on the cut {np.mean(otsu):.3f}", flush=True)
    runs, compare = {}, {}
    if args.pixel_model:
        return train_pixel_model(args, pairs, train_all, val, otsu)
    if args.probe:
        log = json.loads(args.probe_log.read_text()) if args.probe_log.is_file() else {}
        for name in args.probe.split(","):
            t0 = time.perf_counter()
            model, hist = train(train_all, val, args.compare_steps, args.seed, name, label=f"probe, {name}")
            log[f"{name}, real + AI"] = {"steps": args.compare_steps, "train_images": len(train_all), "seed": args.seed,
                                         "val_mean_iou": round(hist[-1][2], 4), "s": round(time.perf_counter() - t0, 1),
                                         "history": hist}
            args.probe_log.parent.mkdir(parents=True, exist_ok=True)
            args.probe_log.write_text(json.dumps(log, indent=1) + "\n")
        return 0
    if args.design:
        design, use_ai, final_set, data_name = args.design, True, train_all, "real + AI"
        old = json.loads(args.model.with_suffix(".json").read_text()) if args.model.with_suffix(".json").is_file() else {}
        compare = {k: v for k, v in old.get("designs_scored", {}).items() if k.split(",")[0] in "ABC"}
        probes = json.loads(args.probe_log.read_text()) if args.probe_log.is_file() else {}
        for name, rec in probes.items():
            compare[f"probe {name}"] = {k: v for k, v in rec.items() if k != "history"}
            runs[f"probe {name}, {rec['steps']} steps"] = rec["history"]
    else:
        design, use_ai, final_set, data_name = _compare(args, train_all, train_real, val, runs, compare)
    t_final = time.perf_counter()
    model, hist = train(final_set, val, args.steps, args.seed, design, label=f"final, {design}")
    final_s = time.perf_counter() - t_final
    runs[f"final: {design}, {data_name}, {args.steps} steps"] = hist
    export(model, args.model)
    d = DESIGNS[design]
    kind, long_side = d.get("features", "bgr"), d.get("long_side", DEFAULT_LONG_SIDE)
    ious = opencv_ious(args.model, val, design)
    torch_ious = evaluate(model, val, long_side, kind)
    card = {
        "model": args.model.name, "bytes": args.model.stat().st_size,
        "parameters": int(sum(p.numel() for p in model.parameters())), "design": design,
        "architecture": f"U-Net {'-'.join(map(str, d['channels']))} channels, {len(d['channels']) - 1} poolings, "
                        f"BN+ReLU, transposed-conv upsampling, 1 logit per pixel; input {FEATURES[kind]} channels "
                        f"({kind}, segmenter.features), NCHW",
        "input_long_side_px": long_side, "input_multiple_px": 2 ** (len(d["channels"]) - 1),
        "input_features": kind, "loss": d.get("loss", "bce_dice"), "real_weight": d.get("real_weight"),
        "threshold_probability": 0.5, "train_crop_px": d["crop"], "train_crop_min_side": d["min_crop"],
        "seed": args.seed, "steps": args.steps, "batch": 8,
        "epochs_equivalent": round(args.steps * 8 / len(final_set), 1),
        "ai_images_used": use_ai, "designs_scored": compare, "designs": {k: {**v, "channels": list(v["channels"])}
                                                                          for k, v in DESIGNS.items()},
        "train_images": sorted(p.n for p in final_set), "validation_images": [p.n for p in val],
        "validation_mean_iou": round(float(np.mean(ious)), 4),
        "validation_mean_iou_torch": round(float(np.mean(torch_ious)), 4),
        "validation_otsu_mean_iou": round(float(np.mean(otsu)), 4),
        "validation_per_image": {p.n: {"segmenter": round(a, 4), "otsu": round(o, 4)} for p, a, o in zip(val, ious, otsu)},
        "final_training_s": round(final_s, 1), "total_s": round(time.perf_counter() - t_start, 1),
        "total_cpu_s": round(time.process_time(), 1),
        "torch": torch.__version__, "threads": torch.get_num_threads(),
        "data": str(TRAIN_DIR.relative_to(SHARED.parent)) if TRAIN_DIR.is_relative_to(SHARED.parent) else str(TRAIN_DIR),
        "data_sha256": {f"image_{p.n}.jpg": p.hashes[0] for p in pairs} | {f"mask_{p.n}.png": p.hashes[1] for p in pairs},
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "test_photos_used": False,
    }
    args.model.with_suffix(".json").write_text(json.dumps(card, indent=1) + "\n")
    figure(runs, float(np.mean(otsu)), args.figure)
    examples(args.figure.with_name("segmenter_validation.jpg"), val, args.model, design)
    print(f"validation mean IoU {card['validation_mean_iou']} (OpenCV; torch {card['validation_mean_iou_torch']}) "
          f"vs plain Otsu {card['validation_otsu_mean_iou']}; wrote {args.model} ({card['bytes']} bytes), "
          f"{args.figure}; {card['total_s']:.0f} s in all", flush=True)
    return 0


def train_pixel_model(args: argparse.Namespace, pairs: list[Pair], train_all: list[Pair], val: list[Pair],
                      otsu: list[float]) -> int:
    """The trees on sampled pixels, exported; the blend with the U-Net chosen on the validation cut."""
    from skl2onnx import to_onnx
    from sklearn import __version__ as sklearn_version
    from sklearn.ensemble import HistGradientBoostingClassifier

    from groundstation.perception import pixels, segmenter

    t0 = time.perf_counter()
    xs, ys, ws = [], [], []
    for p in train_all:
        work = _at_work_size(p.image)
        planes = pixels.features(work)
        mask = cv2.resize(p.mask.astype(np.uint8), work.shape[1::-1], interpolation=cv2.INTER_NEAREST)
        xs.append(planes.reshape(-1, planes.shape[-1]))
        ys.append(pixels.grid_sample(mask).ravel() > 0)
        ws.append(np.full(ys[-1].size, AI_PIXEL_WEIGHT if p.ai else 1.0))
    trees = HistGradientBoostingClassifier(**PIXEL_MODEL, random_state=args.seed)
    trees.fit(np.concatenate(xs), np.concatenate(ys), sample_weight=np.concatenate(ws))
    path = args.model.with_name("oil_pixels.onnx")
    onx = to_onnx(trees, np.zeros((1, len(pixels.NAMES)), np.float32), options={id(trees): {"zipmap": False}},
                  target_opset={"": 17, "ai.onnx.ml": 3})
    path.write_bytes(onx.SerializeToString())
    fit_s = time.perf_counter() - t0
    model = pixels.load.__wrapped__(path)  # read back through onnxruntime, as the ground station runs it
    unet = segmenter.load.__wrapped__(args.model).network_alone()  # whatever its card says
    scores = {}
    for p in val:
        work = _at_work_size(p.image)
        tree_p = model.probability(work)
        unet_p = segmenter.probability(work, unet)
        for w, t in BLEND_GRID:
            found = cv2.resize(w * tree_p + (1 - w) * unet_p, p.mask.shape[::-1], interpolation=cv2.INTER_LINEAR) > t
            scores.setdefault((w, t), []).append(iou(found, p.mask))
    means = {k: round(float(np.mean(v)), 4) for k, v in scores.items()}
    (w_best, t_best) = max(means, key=lambda k: (means[k], -k[0]))
    card_path = args.model.with_suffix(".json")
    card = json.loads(card_path.read_text())
    card["blend"] = {
        "pixel_model": path.name, "bytes": path.stat().st_size, "runtime": "onnxruntime",
        "trees": {**PIXEL_MODEL, "library": f"scikit-learn {sklearn_version} HistGradientBoostingClassifier"},
        "features": list(pixels.NAMES), "work_long_side_px": pixels.WORK_LONG_SIDE, "stride_px": pixels.STRIDE,
        "smooth_sigma_px": pixels.SMOOTH_SIGMA, "training_pixels": int(sum(y.size for y in ys)),
        "ai_pixel_weight": AI_PIXEL_WEIGHT, "seed": args.seed, "train_images": sorted(p.n for p in train_all),
        "weight": w_best, "threshold": t_best, "validation_mean_iou": means[(w_best, t_best)],
        "validation_unet_alone": card.get("validation_mean_iou"),
        "validation_otsu_mean_iou": round(float(np.mean(otsu)), 4),
        "scored": [{"weight": w, "threshold": t, "validation_mean_iou": means[(w, t)]} for w, t in BLEND_GRID],
        "validation_per_image": {p.n: round(scores[(w_best, t_best)][i], 4) for i, p in enumerate(val)},
        "fit_s": round(fit_s, 1), "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "test_photos_used": False,
    }
    card_path.write_text(json.dumps(card, indent=1) + "\n")
    print(f"pixel classifier {path} ({path.stat().st_size} bytes, fitted in {fit_s:.0f} s); blends on the validation "
          f"cut {means}; chosen weight {w_best} cut {t_best}: {means[(w_best, t_best)]} (U-Net alone "
          f"{card.get('validation_mean_iou')}, plain Otsu {np.mean(otsu):.3f})", flush=True)
    return 0


def _at_work_size(image: np.ndarray) -> np.ndarray:
    """The photo as the segmenter's blend sees it (segmenter.downscaled to pixels.work_size)."""
    from groundstation.perception import pixels, segmenter

    return segmenter.downscaled(image, *pixels.work_size(*image.shape[:2]))


def _compare(args: argparse.Namespace, train_all: list[Pair], train_real: list[Pair], val: list[Pair],
             runs: dict, compare: dict) -> tuple[str, bool, list[Pair], str]:
    """The original decisions (module docstring): AI images or not on design A, then A / B / C."""
    # 1. do the AI-generated images help? design A, the same number of steps both ways
    for name, subset in (("real only", train_real), ("real + AI", train_all)):
        model, hist = train(subset, val, args.compare_steps, args.seed, "A", label=f"compare, A, {name}")
        runs[f"A, {name}, {args.compare_steps} steps"] = hist
        compare[f"A, {name}"] = {"steps": args.compare_steps, "train_images": len(subset),
                                 "val_mean_iou": round(hist[-1][2], 4)}
    use_ai = compare["A, real + AI"]["val_mean_iou"] > compare["A, real only"]["val_mean_iou"]
    final_set, data_name = (train_all, "real + AI") if use_ai else (train_real, "real only")
    print(f"AI images {'help' if use_ai else 'do not help'} on the validation cut: {compare}", flush=True)
    # 2. on the chosen data, the same steps: B (wider context: one more pooling, larger crops) and C (wider
    # layers); A underfits (its training IoU on the real photos is about that of the validation cut)
    for name in ("B", "C"):
        model, hist = train(final_set, val, args.compare_steps, args.seed, name, label=f"compare, {name}, {data_name}")
        runs[f"{name}, {data_name}, {args.compare_steps} steps"] = hist
        compare[f"{name}, {data_name}"] = {"steps": args.compare_steps, "train_images": len(final_set),
                                           "val_mean_iou": round(hist[-1][2], 4)}
    design = max("ABC", key=lambda k: (compare[f"{k}, {data_name}"]["val_mean_iou"], k == "A"))
    print(f"design {design} on {data_name} for the final run: {compare}", flush=True)
    return design, use_ai, final_set, data_name


if __name__ == "__main__":
    sys.exit(main())
