"""How hard is the simulated data? Two scikit-learn baselines on the same split.

(a) per point: each detection's rcs, vr_compensated and range (in the 500 ms window's car
    frame) -- what a classifier knows without context;
(b) neighbourhood: the same, plus statistics of the detections within ``--radius`` m in
    the window (count, mean/std of rcs and vr_compensated, mean |vr_compensated|, spatial
    extent) -- the context a graph network aggregates.

Both are class-balanced HistGradientBoosting classifiers trained on the "train" sequences
and scored on every detection of the "validation" sequences (F1-macro over the 6 benchmark
classes, sklearn ``f1_score(average="macro")``), with row-normalised confusion matrices.
Data goes through the project's reader, :func:`radar_pyg.io.radarscenes.iter_windows`.

A nuScenes dataroot (``--root``, or ``--builtin sim-nuscenes-default``; the format is read
from the files, :func:`radar_pyg.data.sources.detect_source`) is read by
:func:`radar_pyg.io.nuscenes.iter_windows` (one 500 ms window per key frame, the reader's
defaults): "train" / "validation" are the official train / val scenes, the classes the 4
of thesis Table A.2 (``nuscenes_thesis``), and STATIC is their None (the points in no box).

``--static-threshold`` adds an honest operating point for the STATIC decision of both
baselines (class-balanced training makes them call too many static detections movers):
a seeded quarter of the train sequences (at least 2) is held out, a classifier fitted on
the rest, and the threshold t of "STATIC when P(static) >= t, else the most likely mover"
chosen on the held-out sequences by F1-macro from ``_operating_point.STATIC_GRID``
(:func:`choose_static_threshold`); the classifier fitted on all train sequences is then
scored on the validation sequences at argmax and at that t. The validation sequences are
never used to choose t.

``--predictions DIR`` writes each baseline's class per test detection (at the chosen threshold
with ``--static-threshold``) as ``DIR/point.csv`` and ``DIR/neighbourhood.csv``, the columns of a
run's predictions.csv, for ``benchmarks/per_object.py``.

``--val-sequences`` names train sequences that are the models' validation split (default
with ``--builtin``: the built-in dataset's validation drives, e.g. sequence_17 ... 20 of
sim-default, :attr:`radar_pyg.data.builtin.SimSpec.val_names`). They are left out of the
training data, so both baselines train on exactly the sequences a model trains on, and
``--static-threshold`` then chooses t on them, with the classifier fitted on all train
sequences (the one that is scored), as a model picks its checkpoint on them;
``--static-speed-bands E1,E2,...`` then also chooses one threshold per band of each
detection's ``|vr_compensated|`` on them, as a model with ``static_speed_bands`` does
(:func:`radar_pyg.lit.operating_point.choose_banded_thresholds`).

    python benchmarks/difficulty.py [--root DIR | --builtin sim-default | --sequences 16 --duration 30 --seed 0]
        [--static-threshold] [--val-sequences sequence_17,sequence_18] [--neighbour-features count,extent]
        [--static-speed-bands 0.2,0.5,1,2] [--json FILE] [--predictions DIR]
    python benchmarks/difficulty.py --builtin sim-nuscenes-default [--static-threshold]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _baseline_data import (  # noqa: E402, F401  (re-exported: _objects.py uses difficulty.split_windows)
    Source,
    open_source,
    split_names,
    split_windows,
    write_baseline_predictions,
)
from _operating_point import (  # noqa: E402, F401  (re-exported: upper_bound.py and the tests use difficulty.*)
    CLASS_NAMES,
    SHORT_NAMES,
    STATIC,
    banded_static_decision,
    choose_static_threshold,
    format_matrix,
    parse_band_edges,
    report,
    score,
    scores,
    speed_bands,
    static_decision,
    validated_banded_point,
    validated_operating_point,
)

POINT_FEATURES = ("rcs", "vr_compensated", "range")
NEIGHBOUR_FEATURES = ("count", "rcs_mean", "rcs_std", "vr_mean", "vr_std", "abs_vr_mean", "extent")


def window_features(fields: dict, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-point features ``[N, 3]`` and neighbourhood features ``[N, 7]`` of one window.

    Neighbours: detections within ``radius`` m (x, y of the window frame), the point
    itself included. ``extent``: RMS distance of the neighbours from their centroid.
    """
    x, y = fields["x"].astype(np.float64), fields["y"].astype(np.float64)
    rcs, vr = fields["rcs"].astype(np.float64), fields["vr_compensated"].astype(np.float64)
    n = x.size
    point = np.stack([rcs, vr, np.hypot(x, y)], axis=1)
    pairs = cKDTree(np.stack([x, y], axis=1)).query_pairs(radius, output_type="ndarray")
    i = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
    j = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])
    cnt = np.bincount(i, minlength=n).astype(np.float64)

    def mean(v):
        """Mean of ``v`` over each point's neighbours."""
        return np.bincount(i, weights=v[j], minlength=n) / cnt

    def std(v):
        """Standard deviation of ``v`` over each point's neighbours."""
        m = mean(v)
        return np.sqrt(np.maximum(np.bincount(i, weights=v[j] ** 2, minlength=n) / cnt - m * m, 0.0))

    cx, cy = mean(x), mean(y)
    extent = np.sqrt(
        np.maximum(np.bincount(i, weights=(x[j] - cx[i]) ** 2 + (y[j] - cy[i]) ** 2, minlength=n) / cnt, 0.0)
    )
    neigh = np.stack([cnt, mean(rcs), std(rcs), mean(vr), std(vr), mean(np.abs(vr)), extent], axis=1)
    return point, neigh


def load_split(root: Path, category: str, radius: float, with_sequence: bool = False, exclude=(), only=None):
    """Features and classes of every detection of the sequences of ``category`` (less
    ``exclude``, or only ``only``, :func:`split_names`): ``(point, neighbourhood, class)``,
    plus with ``with_sequence`` the index (in that order) of each detection's sequence."""
    pts, nbs, ys, seqs = [], [], [], []
    src = open_source(root)
    for k, name in enumerate(split_names(src, category, exclude, only)):
        for w in src.windows(name):
            p, nb = window_features(w.fields, radius)
            pts.append(p), nbs.append(nb), ys.append(w.fields["class_id"])
            seqs.append(np.full(p.shape[0], k, dtype=np.int64))
    out = (np.concatenate(pts), np.concatenate(nbs), np.concatenate(ys))
    return (*out, np.concatenate(seqs)) if with_sequence else out


def fit_classifier(xtr, ytr, seed: int, max_train_per_class: int, sample_weight=None, early_stopping="auto"):
    """The benchmark's ``HistGradientBoostingClassifier`` fitted on ``xtr, ytr``.

    Each class is capped at ``max_train_per_class`` random rows (for speed). Without
    ``sample_weight`` the classes are balanced by sklearn (``class_weight="balanced"``);
    with it, the given weights are used as they are (``class_weight=None``).
    ``early_stopping``: sklearn's (``"auto"``: on above 10 000 rows, with 10 % held out).
    """
    from sklearn.ensemble import HistGradientBoostingClassifier

    rng = np.random.default_rng(seed)
    keep = []
    for c in np.unique(ytr):  # cap the (static) majority for speed; class weights rebalance
        idx = np.nonzero(ytr == c)[0]
        keep.append(idx if idx.size <= max_train_per_class else rng.choice(idx, max_train_per_class, replace=False))
    keep = np.sort(np.concatenate(keep))
    clf = HistGradientBoostingClassifier(
        max_iter=150,
        learning_rate=0.1,
        class_weight="balanced" if sample_weight is None else None,
        early_stopping=early_stopping,
        random_state=seed,
    )
    clf.fit(xtr[keep], ytr[keep], sample_weight=None if sample_weight is None else np.asarray(sample_weight)[keep])
    return clf


def holdout_sequences(n_sequences: int, seed: int, fraction: float = 0.25, minimum: int = 2) -> np.ndarray:
    """Sorted indices of a seeded ``fraction`` (at least ``minimum``, at most all but one)
    of ``n_sequences`` sequences, held out to choose the operating point."""
    if n_sequences < minimum + 1:
        raise ValueError(f"need at least {minimum + 1} train sequences to hold {minimum} out, got {n_sequences}")
    k = min(max(minimum, round(fraction * n_sequences)), n_sequences - 1)
    return np.sort(np.random.default_rng(seed).choice(n_sequences, k, replace=False))


def static_operating_point(
    xtr, ytr, seq, xva, yva, seed: int, max_train_per_class: int, clf_all=None, static: int = STATIC, labels=None
) -> dict:
    """Choose the STATIC threshold on held-out train sequences, score it on validation.

    ``seq``: train sequence index of each row of ``xtr``. A classifier fitted on the
    train sequences outside :func:`holdout_sequences` chooses t on the held-out ones
    (:func:`choose_static_threshold`); ``clf_all`` (default: fitted here on all of
    ``xtr``) is scored on ``xva`` at argmax and at the chosen t.
    """
    n_seq = int(seq.max()) + 1
    held = holdout_sequences(n_seq, seed)
    is_held = np.isin(seq, held)
    clf_fit = fit_classifier(xtr[~is_held], ytr[~is_held], seed, max_train_per_class)
    proba_held = clf_fit.predict_proba(xtr[is_held])
    t, table = choose_static_threshold(proba_held, clf_fit.classes_, ytr[is_held], static=static)
    if clf_all is None:
        clf_all = fit_classifier(xtr, ytr, seed, max_train_per_class)
    proba, c = clf_all.predict_proba(xva), len(CLASS_NAMES) if labels is None else len(labels)
    return {
        "held_out_sequences": held.tolist(),
        "held_out_class_counts": np.bincount(ytr[is_held], minlength=c).tolist(),
        "fit_class_counts": np.bincount(ytr[~is_held], minlength=c).tolist(),
        "selection": table,
        "chosen_t": t,
        "argmax": scores(yva, static_decision(proba, clf_all.classes_, None, static), labels),
        "chosen": scores(yva, static_decision(proba, clf_all.classes_, t, static), labels),
    }


def neighbour_columns(names) -> list[int]:
    """Indices of ``names`` (a sequence or a comma-separated string) in :data:`NEIGHBOUR_FEATURES`."""
    names = [n.strip() for n in names.split(",")] if isinstance(names, str) else list(names)
    unknown = [n for n in names if n not in NEIGHBOUR_FEATURES]
    if unknown or not names:
        raise ValueError(
            f"--neighbour-features {','.join(names)!r}: {unknown or 'none given'} not known; "
            f"use a comma-separated subset of {','.join(NEIGHBOUR_FEATURES)}"
        )
    return [NEIGHBOUR_FEATURES.index(n) for n in names]


def run(
    root: Path,
    radius: float = 1.5,
    seed: int = 0,
    max_train_per_class: int = 40_000,
    static_threshold: bool = False,
    val_sequences=(),
    neighbour_features=NEIGHBOUR_FEATURES,
    predictions: bool = False,
    bands=None,
) -> dict:
    """Both baselines on ``root``; returns F1-macro, per-class F1, confusion matrices, counts.

    ``neighbour_features``: the columns of :data:`NEIGHBOUR_FEATURES` that (b) sees (an
    ablation of the context statistics; the default is all of them).

    ``static_threshold``: also each baseline's operating point (key
    ``"static_operating_point"``; its argmax scores are the baseline's own): chosen on
    ``val_sequences`` when given (:func:`validated_operating_point`; they are then not
    trained on), else on held-out train sequences (:func:`static_operating_point`).

    ``bands``: with ``static_threshold`` and ``val_sequences``, also one threshold per band
    of ``|vr_compensated|`` with these edges (m/s; :func:`validated_banded_point`, key
    ``"static_operating_point"["bands"]``), the models' ``static_speed_bands``.

    ``predictions``: also each baseline's class per test detection (``res[key]["predictions"]``,
    an int array in :func:`load_split` order): at the chosen threshold with
    ``static_threshold``, else at argmax; not JSON."""
    columns = neighbour_columns(neighbour_features)
    val_sequences, src = list(val_sequences or ()), open_source(root)
    labels, static = list(range(len(src.class_names))), src.static
    ptr, ntr, ytr, seq = load_split(src, "train", radius, with_sequence=True, exclude=val_sequences)
    pva, nva, yva = load_split(src, "validation", radius)
    if val_sequences:
        pvl, nvl, yvl = load_split(src, "train", radius, only=val_sequences)
        nvl = nvl[:, columns]
    ntr, nva = ntr[:, columns], nva[:, columns]
    if ytr.size == 0 or yva.size == 0:
        raise ValueError(f"{root}: needs detections in both 'train' and 'validation' sequences")
    res = {
        "n_train": int(ytr.size),
        "n_validation": int(yva.size),
        "class_share_validation": (np.bincount(yva, minlength=len(labels)) / yva.size).tolist(),
        "train_sequences": split_names(src, "train", exclude=val_sequences),
        "val_sequences": val_sequences,
        "class_names": src.class_names,
        "short_names": src.short_names,
        "neighbour_features": [NEIGHBOUR_FEATURES[c] for c in columns],
    }
    for key, xtr, xva in (("point", ptr, pva), ("neighbourhood", np.hstack([ptr, ntr]), np.hstack([pva, nva]))):
        clf = fit_classifier(xtr, ytr, seed, max_train_per_class)
        f1, per, cm = score(yva, clf.predict(xva), labels)
        res[key] = {"f1_macro": f1, "f1_per_class": per, "confusion": cm.tolist()}
        if static_threshold and val_sequences:
            xval = pvl if key == "point" else np.hstack([pvl, nvl])
            res[key]["static_operating_point"] = op = validated_operating_point(
                clf, xval, yvl, xva, yva, val_sequences, static, labels
            )
            if bands:
                op["bands"] = validated_banded_point(clf, xval, yvl, xva, yva, bands, static, labels)
        elif static_threshold:
            res[key]["static_operating_point"] = static_operating_point(
                xtr, ytr, seq, xva, yva, seed, max_train_per_class, clf_all=clf, static=static, labels=labels
            )
        if predictions:
            op = res[key].get("static_operating_point")
            t = None if op is None else op["chosen_t"]
            proba, cls = clf.predict_proba(xva), clf.classes_
            res[key]["predictions"] = (
                banded_static_decision(proba, cls, op["bands"]["chosen_t"], speed_bands(xva[:, 1], bands), static)
                if op is not None and "bands" in op  # at the thresholds by speed band
                else static_decision(proba, cls, t, static)
            )
    return res


def main(argv: list[str] | None = None) -> int:
    """Command line: simulate (or read ``--root``), run both baselines, print the report."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--root", type=Path, help="an existing RadarScenes root or nuScenes dataroot (default: simulate one)"
    )
    ap.add_argument(
        "--builtin", help="use this built-in dataset (e.g. sim-default, from the cache) instead of simulating"
    )
    ap.add_argument("--sequences", type=int, default=16)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--radius", type=float, default=1.5)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument(
        "--static-threshold",
        action="store_true",
        help="also choose the STATIC threshold on held-out train sequences and score it (one more fit per baseline)",
    )
    ap.add_argument(
        "--val-sequences",
        help="comma-separated train sequences left out of training and used to choose the STATIC threshold "
        "(default with --builtin: the built-in dataset's validation drives)",
    )
    ap.add_argument(
        "--neighbour-features",
        default=",".join(NEIGHBOUR_FEATURES),
        help="comma-separated subset of the neighbourhood statistics that (b) sees (an ablation; default: all)",
    )
    ap.add_argument(
        "--static-speed-bands",
        help="with --static-threshold and validation sequences: also one threshold per band of |vr_compensated| "
        "with these comma-separated edges in m/s (the models' static_speed_bands), e.g. 0.2,0.5,1,2",
    )
    ap.add_argument("--json", type=Path, help="also write the numbers to this file")
    ap.add_argument(
        "--predictions",
        type=Path,
        help="also write DIR/point.csv and DIR/neighbourhood.csv: each test detection's class (at the chosen "
        "STATIC threshold with --static-threshold, else argmax), the columns of a run's predictions.csv",
    )
    args = ap.parse_args(argv)
    try:
        neighbour_columns(args.neighbour_features)
    except ValueError as err:
        ap.error(str(err))
    if args.predictions is not None and args.predictions.exists() and not args.predictions.is_dir():
        ap.error(f"--predictions {args.predictions}: a file, not a folder; give a folder for the two csv files")
    try:
        bands = parse_band_edges(args.static_speed_bands, args.static_threshold)
    except ValueError as err:
        ap.error(str(err))
    val_sequences = [v for v in (args.val_sequences or "").split(",") if v]
    if args.val_sequences is None and args.builtin and args.root is None:
        from radar_pyg.data.builtin import BUILTIN

        val_sequences = BUILTIN[args.builtin].val_names
    if bands and not val_sequences:
        ap.error("--static-speed-bands chooses on the models' validation sequences: give --val-sequences or --builtin")
    t0 = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.root
        if root is None and args.builtin:
            from radar_pyg.data.builtin import builtin_root

            root = builtin_root(args.builtin, progress=False)
        if root is None:
            from radar_pyg.sim import simulate_radarscenes

            root = simulate_radarscenes(
                Path(tmp) / "sim", args.sequences, args.duration, args.seed, workers=args.workers, progress=False
            )
        t_sim = time.time() - t0
        res = run(
            root,
            args.radius,
            args.seed,
            static_threshold=args.static_threshold,
            val_sequences=val_sequences,
            neighbour_features=args.neighbour_features,
            predictions=args.predictions is not None,
            bands=bands,
        )
        if args.predictions is not None:
            write_baseline_predictions(args.predictions, root, res)
    res["seconds"] = {"simulate": round(t_sim, 1), "total": round(time.time() - t0, 1)}
    print(report(res, args.radius))
    print(f"\n{res['seconds']}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
