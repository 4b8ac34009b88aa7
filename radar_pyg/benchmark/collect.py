"""The per-run ``results.json`` files of a benchmark folder, read back: the only input of the tables.

:func:`load_runs` reads ``<out>/manifest.json`` (for the settings, the method order and the
job list) and every job's ``runs/<method>/<version>/results.json``; a job without one is
missing (listed, not scored). :func:`fold_scores` averages a method's seeds within each fold,
so the spread over folds is the fold-to-fold spread (with one fold, the official split, the
spread is over the seeds); :func:`run_scores` keys every run by its (fold, seed), the unit
of a paired comparison (two methods' runs of one fold and seed share the split and the seed).
A class's F1 in a run is NaN when the class is neither in that
run's test detections nor predicted (its row and column of the confusion matrix are zero),
the convention of torchmetrics' macro average, so it does not pull the class's mean to 0.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from radar_pyg.benchmark.manifest import read_manifest
from radar_pyg.benchmark.methods import BenchmarkError

METRICS = ("precision_macro", "recall_macro", "accuracy", "f1_macro")


@dataclass
class Run:
    """One finished job: ``method``, ``fold`` (None: official split), ``seed``, ``run_dir``, results.json ``doc``."""

    method: str
    fold: Optional[int]
    seed: int
    run_dir: Path
    doc: dict

    def metric(self, name: str) -> float:
        return float(self.doc["test"][name])

    def per_class_f1(self) -> dict[str, float]:
        """results.json's per-class F1, NaN for a class neither present nor predicted."""
        names = self.doc["class_names"]
        matrix = np.asarray(self.doc["confusion_matrix"], dtype=np.int64)
        out = {}
        for i, name in enumerate(names):
            seen = matrix[i].sum() + matrix[:, i].sum() > 0
            out[name] = float(self.doc["per_class_f1"][name]) if seen else math.nan
        return out


@dataclass
class Benchmark:
    """A benchmark folder read back: its manifest, its methods in order, its finished runs, the missing jobs."""

    out: Path
    manifest: dict
    methods: list[str]
    runs: list[Run]
    missing: list[str]

    def runs_of(self, method: str) -> list[Run]:
        return [r for r in self.runs if r.method == method]


def load_runs(out: str | Path) -> Benchmark:
    """Read the benchmark of ``out`` (module docstring)."""
    manifest = read_manifest(out)
    if manifest is None:
        raise BenchmarkError(f"{out}: no manifest.json; run python -m radar_pyg.benchmark --out {out} first")
    methods = list(manifest["settings"]["methods"])
    runs, missing = [], []
    for key, job in manifest["jobs"].items():
        path = Path(job["run_dir"]) / "results.json"
        if job["method"] not in methods or not path.is_file():
            missing.append(key)
            continue
        runs.append(
            Run(job["method"], job["fold"], int(job["seed"]), Path(job["run_dir"]), json.loads(path.read_text()))
        )
    return Benchmark(Path(out), manifest, methods, runs, missing)


def fold_scores(runs: list[Run], value) -> dict[Optional[int], float]:
    """``fold -> mean over the fold's seeds of value(run)`` (NaN values left out)."""
    by_fold: dict[Optional[int], list[float]] = {}
    for r in runs:
        by_fold.setdefault(r.fold, []).append(value(r))
    out = {}
    for fold, values in by_fold.items():
        finite = [v for v in values if not math.isnan(v)]
        out[fold] = float(np.mean(finite)) if finite else math.nan
    return out


def run_scores(runs: list[Run], value) -> dict[tuple[Optional[int], int], float]:
    """``(fold, seed) -> value(run)`` of every run (a benchmark has one job per method, fold and seed)."""
    return {(r.fold, r.seed): value(r) for r in runs}


def mean_std(values) -> tuple[float, float, int]:
    """Mean, sample standard deviation (ddof 1; NaN for one value) and count of the finite values."""
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=np.float64)
    if v.size == 0:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan, int(v.size)


def spread_values(runs: list[Run], value) -> list[float]:
    """The values the mean +- std of a table is over: per fold (seeds averaged), or per seed on the official split."""
    scores = fold_scores(runs, value)
    if list(scores) == [None]:
        return [value(r) for r in runs]
    return list(scores.values())
