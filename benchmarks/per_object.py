"""Recall per fine label and per object: where predictions of several methods differ.

    python benchmarks/per_object.py --root ROOT NAME=RUN/predictions.csv [NAME=...] [--objects LARGE_VEHICLE]
    python benchmarks/per_object.py --root ROOT --split train --val-sequences S17,S18 --objects LARGE_VEHICLE
    python benchmarks/per_object.py --root ROOT NAME=RUN/predictions.csv [...] --speed-bins 0.2,0.5,1,2

Each ``NAME=PATH`` is a ``predictions.csv`` of ``ROOT``'s test split (category "validation"):
a run's (``python -m radar_pyg.test`` / ``fit``) or a difficulty baseline's
(``benchmarks/difficulty.py --predictions DIR``). Files given under the same NAME are seeds of
one method, shown as mean [min, max]. Every file must hold each test detection once (joined
by ``uuid`` to the root's windows, the classes of ``radarscenes_benchmark``), or the script
stops with a one-line error naming the file.

Printed (Markdown):

1. per fine RadarScenes label (``label_id``) of the road-user classes: the detection recall
   of each method, the objects and detections behind it;
2. per true class: the share of its detections each method gives each class;
3. per class: objects, mean object recall and the share of objects with recall < 0.2;
4. with ``--objects CLASS``: one row per object of that class (its detections, mean
   ``|vr_compensated|`` and range over them, the recall of each method);
5. with ``--speed-bins E1,E2,...``: per true class (STATIC included) and bin of the
   detection's own ``|vr_compensated|`` (``[0, E1)``, ``[E1, E2)``, ..., ``[Ek, inf)`` m/s):
   its detections, and each method's recall and share called STATIC there (where a method
   trades road users for static clutter of the same speed). Over every test detection of
   the files, dropped ones included, so methods and the baselines side by side;
   ``benchmarks/calls_by_speed.py`` gives one checkpoint's calls on its kept detections.

An object is a ``track_id`` of one drive (sequence), over all its windows (the count of
docs/learning.md's tracks); detections without a track id count in 1-2 only. With no
prediction file the tables list what the split holds (objects and detections) without
method columns; ``--split train`` / ``val`` (the root's "train" sequences without / only
those of ``--val-sequences``, the models' validation drives) is for that only, since every
prediction file is of the test split.
RadarScenes roots only (the fine labels and tracks are RadarScenes fields).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from radar_pyg.classes import RADARSCENES_BENCHMARK, RadarScenesLabel
from radar_pyg.io.radarscenes import RadarScenesRoot, iter_windows
from radar_pyg.reports import read_predictions_csv

PROG = "per_object"
NAMES = list(RADARSCENES_BENCHMARK.names)
STATIC = NAMES.index("STATIC")
MISSED = 0.2
"""An object whose recall is below this counts as missed."""


def load_truth(root: Path, category: str = "validation", exclude=(), only=None) -> dict[str, np.ndarray]:
    """Per detection of ``root``'s ``category`` (every 500 ms window of those sequences, less
    ``exclude``, or of ``only`` among them when given):
    ``uuid``, ``y`` (class of ``radarscenes_benchmark``), ``fine`` (``label_id``), ``object``
    (``"<sequence>/<track_id>"``, ``""`` without a track id), ``speed`` (``|vr_compensated|``,
    m/s) and ``range`` (m, from the car in the window's frame)."""
    cols = {k: [] for k in ("uuid", "y", "fine", "object", "speed", "range")}
    names = RadarScenesRoot(root).sequences(category)
    unknown = sorted(set(exclude) - set(names)) if only is None else sorted(set(only) - set(names))
    if unknown:
        raise ValueError(f"{root}: {unknown[0]} is not a {category!r} sequence; check --val-sequences")
    for name in names:
        if name in exclude or (only is not None and name not in only):
            continue
        for w in iter_windows(root, name, window_ms=500, mapping=RADARSCENES_BENCHMARK):
            f = w.fields
            track = np.asarray(f["track_id"], dtype=str)
            cols["uuid"].append(np.asarray(f["uuid"], dtype=str)), cols["y"].append(f["class_id"])
            cols["fine"].append(f["label_id"])
            cols["object"].append(np.where(track == "", "", np.char.add(name + "/", track)))
            cols["speed"].append(np.abs(f["vr_compensated"])), cols["range"].append(np.hypot(f["x"], f["y"]))
    if not cols["uuid"]:
        raise ValueError(f"{root}: no {category!r} sequence with detections")
    return {k: np.concatenate(v) for k, v in cols.items()}


def align(truth: dict, path: Path, index: dict[str, int] | None = None) -> np.ndarray:
    """The class ``pred_id`` of ``path`` for each detection of ``truth`` (joined by uuid;
    ``index``: uuid -> row of ``truth``, built here when not given)."""
    p = read_predictions_csv(path)
    if p["uuid"].size != p["pred_id"].size or (p["uuid"] == "").any():
        raise ValueError(f"{path}: rows without a uuid; write it with a radar_pyg run or difficulty.py --predictions")
    index = {u: i for i, u in enumerate(truth["uuid"])} if index is None else index
    at = np.fromiter((index.get(u, -1) for u in p["uuid"]), dtype=np.int64, count=p["uuid"].size)
    if (at < 0).any():
        raise ValueError(
            f"{path}: detection {p['uuid'][at < 0][0]} is not in the root's test split; give the root of the run"
        )
    if at.size != truth["uuid"].size or np.unique(at).size != at.size:
        raise ValueError(
            f"{path}: {np.unique(at).size} distinct of {at.size} rows for the root's {truth['uuid'].size} test "
            "detections; each detection must be there once"
        )
    if (p["true_id"] >= 0).any() and not np.array_equal(p["true_id"], truth["y"][at]):
        raise ValueError(f"{path}: true_id differs from the root's classes (another mapping or root?)")
    pred = np.empty(at.size, dtype=np.int64)
    pred[at] = p["pred_id"]
    return pred


def object_recall(truth: dict, preds: np.ndarray) -> dict[str, np.ndarray]:
    """Per non-STATIC tracked object: ``object``, ``cls``, ``fine``, ``n`` (detections), mean
    ``speed`` and ``range`` over them, and ``recall`` ``[methods, objects]`` of ``preds``."""
    keep = (truth["object"] != "") & (truth["y"] != STATIC)
    objects, inv = np.unique(truth["object"][keep], return_inverse=True)
    out = {"object": objects, "n": np.bincount(inv, minlength=objects.size)}
    for key in ("cls", "fine"):
        out[key] = np.zeros(objects.size, dtype=np.int64)
        out[key][inv] = truth["y" if key == "cls" else "fine"][keep]
    for key in ("speed", "range"):
        out[key] = np.bincount(inv, weights=truth[key][keep], minlength=objects.size) / out["n"]
    hit = preds[:, keep] == truth["y"][keep]
    out["recall"] = (
        np.stack([np.bincount(inv, weights=h, minlength=objects.size) / out["n"] for h in hit])
        if len(hit)
        else np.zeros((0, objects.size))
    )
    return out


def _cell(values: np.ndarray) -> str:
    return f"{values[0]:.2f}" if values.size == 1 else f"{values.mean():.2f} [{values.min():.2f}, {values.max():.2f}]"


def report(truth: dict, methods: dict[str, np.ndarray], objects_of: str | None = None) -> str:
    """The Markdown tables of the module docstring; ``methods``: name -> ``[seeds, detections]``."""
    names = list(methods)
    head = "".join(f" {m} ({len(methods[m])}) |" for m in names)
    out = [f"| fine label | objects | detections |{head}", "|---|---|---|" + "---|" * len(names)]
    for lab in np.unique(truth["fine"][truth["y"] != STATIC]):
        s = (truth["fine"] == lab) & (truth["y"] != STATIC)
        n_obj = np.unique(truth["object"][s & (truth["object"] != "")]).size
        cells = "".join(f" {_cell((methods[m][:, s] == truth['y'][s]).mean(1))} |" for m in names)
        out.append(f"| {RadarScenesLabel(int(lab)).name} | {n_obj} | {int(s.sum())} |{cells}")
    if names:
        out += ["", "| true class | method | " + " | ".join(NAMES) + " |", "|---|---|" + "---|" * len(NAMES)]
    for c in range(len(NAMES) if names else 0):
        s = truth["y"] == c
        if c == STATIC or not s.any():
            continue
        for m in names:
            share = np.mean([np.bincount(p[s], minlength=len(NAMES)) / s.sum() for p in methods[m]], axis=0)
            out.append(f"| {NAMES[c]} | {m} | " + " | ".join(f"{v:.2f}" for v in share) + " |")
    stacked = np.concatenate([methods[m] for m in names]) if names else np.zeros((0, truth["y"].size), np.int64)
    obj = object_recall(truth, stacked)
    cls, n = obj["cls"], obj["n"]
    split = np.cumsum([len(methods[m]) for m in names])[:-1]
    per = dict(zip(names, np.split(obj["recall"], split)))
    out += [
        "",
        "| class | objects |"
        + "".join(f" {m}: object recall |" for m in names)
        + "".join(f" {m}: missed (< {MISSED}) |" for m in names),
        "|---|---|" + "---|" * 2 * len(names),
    ]
    for c in np.unique(cls):
        s = cls == c
        rc = "".join(f" {_cell(per[m][:, s].mean(1))} |" for m in names)
        ms = "".join(f" {_cell((per[m][:, s] < MISSED).mean(1))} |" for m in names)
        out.append(f"| {NAMES[c]} | {int(s.sum())} |{rc}{ms}")
    if objects_of is not None:
        c = NAMES.index(objects_of)
        out += [
            "",
            f"| {NAMES[c]} object | fine label | detections | mean abs(v_r) (m/s) | mean range (m) |{head}",
            "|---|---|---|---|---|" + "---|" * len(names),
        ]
        for i in np.flatnonzero(cls == c)[np.argsort(n[cls == c], kind="stable")]:
            cells = "".join(f" {_cell(per[m][:, i])} |" for m in names)
            out.append(
                f"| {obj['object'][i]} | {RadarScenesLabel(int(obj['fine'][i])).name} | {int(n[i])} | "
                f"{obj['speed'][i]:.1f} | {obj['range'][i]:.1f} |{cells}"
            )
    return "\n".join(out)


def parse_edges(text: str) -> np.ndarray:
    """``"0.2,0.5,1"`` -> the bin edges (m/s), strictly increasing and positive, or ValueError."""
    try:
        edges = np.array([float(v) for v in text.split(",") if v.strip()])
    except ValueError:
        edges = np.zeros(0)
    if edges.size == 0 or not np.isfinite(edges).all() or (edges <= 0).any() or (np.diff(edges) <= 0).any():
        raise ValueError(f"--speed-bins {text!r}: give increasing positive speeds in m/s, e.g. 0.2,0.5,1,2")
    return edges


def speed_table(truth: dict, methods: dict[str, np.ndarray], edges: np.ndarray) -> str:
    """Table 5 of the module docstring: per true class and ``|vr_compensated|`` bin, the
    detections and each method's recall / share called STATIC (mean [min, max] over seeds)."""
    names = list(methods)
    bounds = np.concatenate([[0.0], edges, [np.inf]])
    out = [
        "| true class | abs(v_r) (m/s) | detections |" + "".join(f" {m}: recall | {m}: called STATIC |" for m in names),
        "|---|---|---|" + "---|" * 2 * len(names),
    ]
    which = np.searchsorted(edges, truth["speed"], side="right")  # bin b: bounds[b] <= speed < bounds[b + 1]
    for c in range(len(NAMES)):
        for b in range(bounds.size - 1):
            s = (truth["y"] == c) & (which == b)
            if not s.any():
                continue
            hi = "inf" if np.isinf(bounds[b + 1]) else f"{bounds[b + 1]:g}"
            cells = "".join(
                f" {_cell((methods[m][:, s] == c).mean(1))} | {_cell((methods[m][:, s] == STATIC).mean(1))} |"
                for m in names
            )
            out.append(f"| {NAMES[c]} | {bounds[b]:g}-{hi} | {int(s.sum())} |{cells}")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", required=True, type=Path, help="the RadarScenes root the predictions are of")
    ap.add_argument("predictions", nargs="*", help="NAME=PATH of a predictions.csv (the same NAME: seeds)")
    ap.add_argument("--objects", help=f"also one row per object of this class (one of {NAMES[:STATIC]})")
    ap.add_argument(
        "--split",
        choices=("test", "train", "val"),
        default="test",
        help="the sequences listed (train, val: no predictions)",
    )
    ap.add_argument("--val-sequences", default="", help="comma-separated train sequences of the validation split")
    ap.add_argument("--speed-bins", help="also recall per class and abs(vr_compensated) bin, e.g. 0.2,0.5,1,2 (m/s)")
    args = ap.parse_args(argv)
    if args.split != "test" and args.predictions:
        print(
            f"{PROG}: --split {args.split}: prediction files are of the test split; drop them or --split",
            file=sys.stderr,
        )
        return 2
    val = [s for s in args.val_sequences.split(",") if s]
    if args.split == "test" and val:
        print(f"{PROG}: --val-sequences lists train drives: give it with --split train or val", file=sys.stderr)
        return 2
    if args.split == "val" and not val:
        print(f"{PROG}: --split val: name the validation drives with --val-sequences", file=sys.stderr)
        return 2
    if args.objects is not None and args.objects not in NAMES[:STATIC]:
        print(f"{PROG}: --objects {args.objects!r}: give one of {NAMES[:STATIC]}", file=sys.stderr)
        return 2
    try:
        edges = None if args.speed_bins is None else parse_edges(args.speed_bins)
    except ValueError as err:
        print(f"{PROG}: {err}", file=sys.stderr)
        return 2
    if edges is not None and not args.predictions:
        print(f"{PROG}: --speed-bins compares methods: give at least one NAME=PATH", file=sys.stderr)
        return 2
    pairs = [p.partition("=") for p in args.predictions]
    bad = [p for p, (_, eq, path) in zip(args.predictions, pairs) if not eq or not path]
    if bad:
        print(f"{PROG}: {bad[0]!r}: give NAME=PATH (e.g. radar_dgcnn=RUN/predictions.csv)", file=sys.stderr)
        return 2
    try:
        if args.split == "test":
            truth = load_truth(args.root)
        else:
            truth = load_truth(args.root, "train", **({"only": val} if args.split == "val" else {"exclude": val}))
        index = {u: i for i, u in enumerate(truth["uuid"])}
        methods: dict[str, list] = {}
        for name, _, path in pairs:
            methods.setdefault(name, []).append(align(truth, Path(path), index))
    except (ValueError, OSError) as err:
        print(f"{PROG}: {err}", file=sys.stderr)
        return 2
    stacked = {m: np.stack(v) for m, v in methods.items()}
    print(report(truth, stacked, args.objects))
    if edges is not None:
        print("\n" + speed_table(truth, stacked, edges))
    return 0


if __name__ == "__main__":
    sys.exit(main())
