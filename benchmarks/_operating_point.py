"""The STATIC operating point of the difficulty baselines (benchmarks/difficulty.py) and their scores.

The rule of :mod:`radar_pyg.lit.operating_point` on numpy class probabilities of a
scikit-learn classifier (columns: its ``classes_``): "STATIC when P(static) >= t, else the
most likely other class", t chosen by F1-macro from :data:`STATIC_GRID`; scores with
scikit-learn's ``f1_score(average="macro")``.
"""

from __future__ import annotations

import numpy as np

from radar_pyg.classes import RADARSCENES_BENCHMARK

CLASS_NAMES = RADARSCENES_BENCHMARK.names
STATIC = 5
STATIC_GRID = (None, 0.5, 0.3, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5)
"""Candidate operating points of the STATIC decision: ``None`` is argmax, a number t means
STATIC when P(static) >= t, else the most likely other class. The entries below 0.005 (since
2026-12-25) are the models' (:data:`radar_pyg.lit.operating_point.STATIC_GRID`), so that
thresholds by speed band have the same candidates on both sides."""


def score(yva, pred, labels=None):
    """F1-macro, per-class F1 and the row-normalised confusion matrix of ``pred`` against
    ``yva`` over ``labels`` (default: the 6 benchmark classes)."""
    from sklearn.metrics import confusion_matrix, f1_score

    labels = list(range(len(CLASS_NAMES))) if labels is None else list(labels)
    f1 = f1_score(yva, pred, labels=labels, average="macro", zero_division=0)
    per_class = f1_score(yva, pred, labels=labels, average=None, zero_division=0)
    cm = confusion_matrix(yva, pred, labels=labels).astype(np.float64)
    cm = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
    return float(f1), per_class.tolist(), cm


def static_decision(proba: np.ndarray, classes: np.ndarray, t: float | None, static: int = STATIC) -> np.ndarray:
    """Class per row of ``proba`` (columns: ``classes``): argmax if ``t`` is None, else
    ``static`` when its probability is >= ``t`` and the most likely other class otherwise."""
    classes = np.asarray(classes)
    if t is None:
        return classes[proba.argmax(axis=1)]
    col = list(classes).index(static)
    others = proba.copy()
    others[:, col] = -np.inf
    return np.where(proba[:, col] >= t, static, classes[others.argmax(axis=1)])


def choose_static_threshold(
    proba: np.ndarray, classes: np.ndarray, y: np.ndarray, grid=STATIC_GRID, static: int = STATIC
) -> tuple[float | None, list[dict]]:
    """The operating point of ``grid`` with the highest F1-macro of
    :func:`static_decision` against ``y`` (over the classes present in ``y``; ties: the
    earlier grid entry), and every candidate's ``{"t", "f1_macro"}``."""
    labels = np.unique(y)
    table = [{"t": t, "f1_macro": score(y, static_decision(proba, classes, t, static), labels)[0]} for t in grid]
    best = max(range(len(table)), key=lambda i: (table[i]["f1_macro"], -i))
    return table[best]["t"], table


def speed_bands(speed: np.ndarray, edges) -> np.ndarray:
    """Band of each ``|speed|`` for increasing ``edges`` (m/s): b with ``edges[b-1] <= |speed| <
    edges[b]``, the rule of :func:`radar_pyg.lit.operating_point.speed_band`."""
    from radar_pyg.lit.operating_point import check_band_edges

    check_band_edges(list(edges))
    return np.searchsorted(np.asarray(edges, dtype=np.float64), np.abs(speed), side="right")


def parse_band_edges(text: str | None, static_threshold: bool) -> list[float] | None:
    """``--static-speed-bands E1,E2,...`` as a list of edges (None when not given)."""
    if text is None:
        return None
    try:
        edges = [float(e) for e in text.split(",")]
        speed_bands(np.zeros(1), edges)
    except ValueError:
        raise ValueError(
            f"--static-speed-bands {text!r}: give increasing positive speeds in m/s, e.g. 0.2,0.5,1,2"
        ) from None
    if not static_threshold:
        raise ValueError("--static-speed-bands needs --static-threshold")
    return edges


def band_report(key: str, r: dict, class_names) -> str:
    """One printed line of :func:`validated_banded_point`'s result ``r`` for baseline ``key``."""
    return (
        f"({key}) STATIC thresholds by |vr_compensated| band, edges {r['edges']} m/s, chosen on the validation "
        f"sequences: {['argmax' if t is None else t for t in r['chosen_t']]} (val {r['val_f1_macro']:.3f}); "
        f"validation F1-macro {r['chosen']['f1_macro']:.3f}  per class "
        + ", ".join(f"{n} {v:.2f}" for n, v in zip(class_names, r["chosen"]["f1_per_class"]))
    )


def banded_static_decision(proba, classes, thresholds, band, static: int = STATIC) -> np.ndarray:
    """:func:`static_decision` with ``thresholds[band[i]]`` on row i."""
    pred = np.empty(proba.shape[0], dtype=np.asarray(classes).dtype)
    for b, t in enumerate(thresholds):
        rows = band == b
        pred[rows] = static_decision(proba[rows], classes, t, static)
    return pred


def _f1_of_confusion(cm: np.ndarray, labels: np.ndarray) -> float:
    """scikit-learn's F1-macro (``zero_division=0``) over ``labels`` of the full confusion ``cm``."""
    tp = np.diag(cm)[labels].astype(np.float64)
    denom = (cm.sum(0) + cm.sum(1))[labels]
    return float(np.where(denom > 0, 2 * tp / np.maximum(denom, 1), 0.0).mean())


def choose_banded_thresholds(proba, classes, y, band, num_bands: int, grid=STATIC_GRID, static: int = STATIC, rounds=3):
    """One t of ``grid`` per speed band (the rule of
    :func:`radar_pyg.lit.operating_point.choose_banded_thresholds`): from
    :func:`choose_static_threshold`'s t in every band, coordinate ascent of F1-macro over the
    classes present in ``y``; returns the thresholds and their F1-macro."""
    from radar_pyg.lit.operating_point import ascend_bands

    labels = np.unique(y)
    k = int(max(np.max(classes), np.max(y))) + 1
    cm = np.zeros((num_bands, len(grid), k, k), dtype=np.int64)
    for j, t in enumerate(grid):
        pred = static_decision(proba, classes, t, static)
        for b in range(num_bands):
            rows = band == b
            cm[b, j] = np.bincount(y[rows] * k + pred[rows], minlength=k * k).reshape(k, k)
    idx, best = ascend_bands(
        lambda idx: _f1_of_confusion(sum(cm[b, j] for b, j in enumerate(idx)), labels), cm.shape[:2], rounds
    )
    return [grid[j] for j in idx], best


def scores(y, pred, labels=None) -> dict:
    f1, per, cm = score(y, pred, labels)
    return {"f1_macro": f1, "f1_per_class": per, "confusion": cm.tolist()}


SHORT_NAMES = ("car", "ped", "group", "2-wheel", "large", "static")


def format_matrix(cm: np.ndarray, short: tuple[str, ...] = SHORT_NAMES) -> str:
    """A row-normalised confusion matrix as a Markdown table (rows: true, columns: predicted)."""
    lines = ["| true \\ pred | " + " | ".join(short) + " |", "|---" * (len(short) + 1) + "|"]
    for name, row in zip(short, cm):
        lines.append(f"| {name} | " + " | ".join(f"{100 * v:.1f}" for v in row) + " |")
    return "\n".join(lines)


def validated_banded_point(clf, xval, yval, xva, yva, edges, static: int = STATIC, labels=None) -> dict:
    """One STATIC threshold per band of ``|vr_compensated|`` (column 1 of the point features)
    with ``edges`` (m/s), chosen on the models' validation sequences ``xval, yval``
    (:func:`choose_banded_thresholds`), scored on the test (``"validation"``) sequences."""
    bands = len(edges) + 1
    t, f1 = choose_banded_thresholds(clf.predict_proba(xval), clf.classes_, yval, speed_bands(xval[:, 1], edges), bands)
    pred = banded_static_decision(clf.predict_proba(xva), clf.classes_, t, speed_bands(xva[:, 1], edges), static)
    return {"edges": list(edges), "chosen_t": t, "val_f1_macro": f1, "chosen": scores(yva, pred, labels)}


def validated_operating_point(clf, xval, yval, xva, yva, val_names, static: int = STATIC, labels=None) -> dict:
    """Choose the STATIC threshold of ``clf`` (fitted on all train sequences) on the models'
    validation sequences ``xval, yval``; score it on the test (``"validation"``) sequences."""
    t, table = choose_static_threshold(clf.predict_proba(xval), clf.classes_, yval, static=static)
    proba = clf.predict_proba(xva)
    return {
        "held_out_sequences": list(val_names),
        "held_out_class_counts": np.bincount(
            yval, minlength=len(CLASS_NAMES) if labels is None else len(labels)
        ).tolist(),
        "fit_class_counts": None,
        "selection": table,
        "chosen_t": t,
        "argmax": scores(yva, static_decision(proba, clf.classes_, None, static), labels),
        "chosen": scores(yva, static_decision(proba, clf.classes_, t, static), labels),
    }


def report(res: dict, radius: float) -> str:
    """The printed report of ``benchmarks/difficulty.py``'s result ``res``: both baselines'
    scores and confusions, and their operating points where chosen."""
    out = []
    out.append(f"(b) sees the neighbourhood statistics {','.join(res['neighbour_features'])} within {radius} m")
    out.append(
        f"train sequences {res['train_sequences']}, not trained on (val) {res['val_sequences']}; "
        f"train {res['n_train']} / validation {res['n_validation']} detections; "
        f"validation class shares % {[round(100 * s, 2) for s in res['class_share_validation']]}"
    )
    for key in ("point", "neighbourhood"):
        r = res[key]
        out.append(
            f"\n({key}) F1-macro {r['f1_macro']:.3f}  per class "
            + ", ".join(f"{n} {v:.2f}" for n, v in zip(res["class_names"], r["f1_per_class"]))
        )
        out.append(format_matrix(np.array(r["confusion"]), res["short_names"]))
    for key in ("point", "neighbourhood"):
        op = res[key].get("static_operating_point")
        if op is None:
            continue
        out.append(
            f"\n({key}) STATIC operating point chosen on held-out train sequences {op['held_out_sequences']} "
            f"(class counts {op['held_out_class_counts']}; fit counts {op['fit_class_counts'] or 'all train'}): "
            + ", ".join(f"{'argmax' if r['t'] is None else r['t']} {r['f1_macro']:.3f}" for r in op["selection"])
            + f" -> t = {'argmax' if op['chosen_t'] is None else op['chosen_t']}"
        )
        for name in ("argmax", "chosen"):
            r = op[name]
            out.append(
                f"({key}, all train, validation) {name}: F1-macro {r['f1_macro']:.3f}  per class "
                + ", ".join(f"{n} {v:.2f}" for n, v in zip(res["class_names"], r["f1_per_class"]))
            )
        out.append(format_matrix(np.array(op["chosen"]["confusion"]), res["short_names"]))
        if "bands" in op:
            out.append(band_report(key, op["bands"], res["class_names"]))
    return "\n".join(out)
