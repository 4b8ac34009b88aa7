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
STATIC_GRID = (None, 0.5, 0.3, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005)
"""Candidate operating points of the STATIC decision: ``None`` is argmax, a number t means
STATIC when P(static) >= t, else the most likely other class."""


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
