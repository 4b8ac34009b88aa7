"""The thesis's comparison tables from a benchmark folder's per-run results.json files.

:func:`write_tables` writes into the benchmark folder, each table as Markdown (all in
``tables.md``) and as CSV (``#`` header lines, then the rows; ``pandas.read_csv(path,
comment="#")`` reads them), each headed by the data, folds, seeds, machine and code version
(:func:`header_lines`):

* ``table_5_1.csv`` (Table 5.1 / 5.3 shape): per method, macro precision, macro recall,
  accuracy and F1-macro as mean +- std over the folds (a method's seeds averaged within a
  fold; thesis Eq. 5.6 F1-macro), and the per-class F1 (:mod:`radar_pyg.benchmark.collect`);
* ``table_5_2.csv`` (Table 5.2 shape): parameters, size (MB), time per batch of 4 windows
  (ms; median wall and process CPU time, measured on this machine by
  :mod:`radar_pyg.benchmark.complexity`), F1-macro;
* ``table_5_4.csv`` (Table 5.4 shape): the RadGT ablation rows present among the methods
  (``radar_dgcnn`` = GFSM and TSM off, ``radgt_no_gfsm``, ``radgt_no_tsm``, ``radgt``), per-class F1;
* ``table_8.csv`` (Table 8 shape): cluster classifiers (runs whose results.json has
  ``per_cluster``), by feature vector, F1-macro per cluster and per detection;
* ``paired_vs_radar_dgcnn.csv``: each method against ``radar_dgcnn`` on the (fold, seed)
  pairs both have (a fold's runs of one seed share the split and the seed): mean and sample
  std of the per-pair F1-macro differences, and the paired t-test (``scipy.stats.ttest_rel``),
  so a difference can be read against the fold and seed noise (on the official split the
  pairs are the seeds; with k folds and s seeds there are k * s pairs, the s of one fold
  sharing its split);
* ``fold_scores.csv``: every run's scores (method, fold, seed), what the other tables are made of;
* the plots of :mod:`radar_pyg.benchmark.plots`.

``python -m radar_pyg.benchmark.tables DIR`` writes them again from DIR's files (e.g. after
more jobs finished elsewhere). A table whose rows are absent (no RadGT ablation, no cluster
classifier, no radar_dgcnn) is replaced by a one-line note saying why.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Callable, Optional, Sequence

from radar_pyg.benchmark.collect import (
    METRICS,
    Benchmark,
    Run,
    load_runs,
    mean_std,
    run_scores,
    spread_values,
)

REFERENCE = "radar_dgcnn"
ABLATION = {
    "radar_dgcnn": (False, False),
    "radgt_no_gfsm": (False, True),
    "radgt_no_tsm": (True, False),
    "radgt": (True, True),
}
"""Table 5.4's rows: method -> (GFSM, TSM)."""
LABELS = {"precision_macro": "precision", "recall_macro": "recall", "accuracy": "accuracy", "f1_macro": "F1-macro"}


def header_lines(bench: Benchmark) -> list[str]:
    """Data, folds, seeds, machine and code version of the benchmark (from its manifest)."""
    m, s = bench.manifest, bench.manifest["settings"]
    data = s["data"]
    folds = s["folds"]
    fold_text = "official split" if folds == "official" else f"{folds}-fold cross-validation by sequence"
    machine = m.get("machine", {})
    code = m.get("code", {})
    return [
        f"data: {data['name']}"
        + (f" (root {data['root']})" if data.get("root") else "")
        + (f", piece {data['piece']}" if data.get("piece") else ", each method's own data piece"),
        f"folds: {fold_text} (split seed {s['split_seed']}); seeds: {', '.join(map(str, s['seeds']))}"
        + (f"; overrides: {' '.join(s['overrides'])}" if s.get("overrides") else ""),
        f"machine: {machine.get('cpu', '?')} x{machine.get('cpu_count', '?')}"
        + (f", GPU {machine['gpu']}" if machine.get("gpu") else "")
        + f", host {machine.get('host', '?')}, torch {machine.get('torch', '?')}",
        f"code: radar_pyg {code.get('version', '?')} commit {code.get('commit', '?')}"
        + (" (uncommitted changes)" if code.get("dirty") else ""),
        f"runs: {len(bench.runs)} finished"
        + (f", {len(bench.missing)} missing: {', '.join(bench.missing)}" if bench.missing else ""),
    ]


def _fmt(mean: float, std: float) -> str:
    if math.isnan(mean):
        return "n/a"
    return f"{mean:.3f}" if math.isnan(std) else f"{mean:.3f} ± {std:.3f}"


class Table:
    """A titled table: ``columns``, ``rows`` of display strings, ``csv_rows`` of raw values, or a ``note``."""

    def __init__(self, name: str, title: str, columns: Sequence[str], csv_columns: Sequence[str]) -> None:
        self.name, self.title = name, title
        self.columns, self.csv_columns = list(columns), list(csv_columns)
        self.rows: list[list[str]] = []
        self.csv_rows: list[list] = []
        self.note: Optional[str] = None

    def markdown(self) -> str:
        lines = [f"## {self.title}", ""]
        if self.note:
            return "\n".join(lines + [f"*{self.note}*", ""])
        lines.append("| " + " | ".join(self.columns) + " |")
        lines.append("|" + "---|" * len(self.columns))
        lines += ["| " + " | ".join(r) + " |" for r in self.rows]
        return "\n".join(lines + [""])

    def write_csv(self, folder: Path, header: Sequence[str]) -> Path:
        path = folder / f"{self.name}.csv"
        with open(path, "w", newline="") as fh:
            for line in [self.title, *header] + ([f"note: {self.note}"] if self.note else []):
                fh.write(f"# {line}\n")
            writer = csv.writer(fh)
            writer.writerow(self.csv_columns)
            writer.writerows(self.csv_rows)
        return path


def _stat(runs: list[Run], value: Callable[[Run], float]) -> tuple[float, float, int]:
    return mean_std(spread_values(runs, value))


def _class_names(bench: Benchmark, methods: Sequence[str]) -> list[str]:
    names: list[str] = []
    for r in bench.runs:
        if r.method in methods:
            names += [n for n in r.doc["class_names"] if n not in names]
    return names


def _per_class(runs: list[Run], name: str) -> tuple[float, float, int]:
    return _stat(runs, lambda r: r.per_class_f1().get(name, math.nan))


def table_scores(bench: Benchmark, methods: Sequence[str]) -> Table:
    """Table 5.1 / 5.3 shape (module docstring)."""
    classes = _class_names(bench, methods)
    cols = ["method", "runs", *(LABELS[m] for m in METRICS), *(f"F1 {c}" for c in classes)]
    csv_cols = ["method", "runs", "folds"] + [f"{m}_{s}" for m in METRICS for s in ("mean", "std")]
    csv_cols += [f"f1_{c}_{s}" for c in classes for s in ("mean", "std")]
    t = Table("table_5_1", "Table 5.1 / 5.3: test scores, mean ± std over the folds", cols, csv_cols)
    for method in methods:
        runs = bench.runs_of(method)
        if not runs:
            continue
        stats = [_stat(runs, lambda r, m=m: r.metric(m)) for m in METRICS]
        per_class = [_per_class(runs, c) for c in classes]
        t.rows.append([method, str(len(runs)), *(_fmt(a, b) for a, b, _ in stats + per_class)])
        t.csv_rows.append([method, len(runs), stats[-1][2], *(v for a, b, _ in stats + per_class for v in (a, b))])
    if not t.rows:
        t.note = "no finished run yet"
    return t


def table_complexity(bench: Benchmark, methods: Sequence[str], complexity: dict[str, dict]) -> Table:
    """Table 5.2 shape; ``complexity``: method -> :func:`radar_pyg.benchmark.complexity.measure`'s document."""
    cols = ["method", "parameters", "size (MB)", "time / batch of 4 (ms, wall)", "CPU time / batch (ms)", "F1-macro"]
    csv_cols = [
        "method",
        "parameters",
        "size_mb",
        "time_ms",
        "cpu_ms",
        "repeats",
        "threads",
        "f1_macro_mean",
        "f1_macro_std",
    ]
    t = Table(
        "table_5_2", "Table 5.2: complexity, time per batch of 4 windows (this machine), F1-macro", cols, csv_cols
    )
    for method in methods:
        c, runs = complexity.get(method), bench.runs_of(method)
        if c is None or not runs:
            continue
        f1 = _stat(runs, lambda r: r.metric("f1_macro"))
        t.rows.append(
            [
                method,
                f"{c['parameters']:,}",
                f"{c['size_mb']:.2f}",
                f"{c['time_ms']:.1f}",
                f"{c['cpu_ms']:.1f}",
                _fmt(f1[0], f1[1]),
            ]
        )
        t.csv_rows.append(
            [method, c["parameters"], c["size_mb"], c["time_ms"], c["cpu_ms"], c["repeats"], c["threads"], f1[0], f1[1]]
        )
    if not t.rows:
        t.note = "no method with a finished run and a measured checkpoint"
    else:
        some = next(iter(complexity.values()))
        t.title += (
            f" (median of {some['repeats']} forward passes in eval mode after {some['warmup']} warm-up, "
            f"{some['threads']} thread(s), on {some.get('device', 'cpu')})"
        )
    return t


def table_ablation(bench: Benchmark, methods: Sequence[str]) -> Table:
    """Table 5.4 shape: the RadGT ablation rows present (module docstring)."""
    present = [m for m in ABLATION if m in methods and bench.runs_of(m)]
    classes = _class_names(bench, present)
    cols = ["method", "GFSM", "TSM", *(f"F1 {c}" for c in classes), "F1-macro"]
    csv_cols = ["method", "gfsm", "tsm"] + [f"f1_{c}_{s}" for c in classes + ["macro"] for s in ("mean", "std")]
    t = Table("table_5_4", "Table 5.4: RadGT ablation (GFSM / TSM), per-class test F1", cols, csv_cols)
    if not any(m.startswith("radgt") for m in present):
        t.note = "skipped: no RadGT ablation method (radgt, radgt_no_gfsm, radgt_no_tsm) among the finished methods"
        return t
    for method in present:
        runs, (gfsm, tsm) = bench.runs_of(method), ABLATION[method]
        stats = [_per_class(runs, c) for c in classes] + [_stat(runs, lambda r: r.metric("f1_macro"))]
        marks = ["✓" if gfsm else "✗", "✓" if tsm else "✗"]
        t.rows.append([method, *marks, *(_fmt(a, b) for a, b, _ in stats)])
        t.csv_rows.append([method, gfsm, tsm, *(v for a, b, _ in stats for v in (a, b))])
    return t


def _feature_of(run: Run) -> str:
    import yaml

    try:
        cfg = yaml.safe_load((run.run_dir / "config.yaml").read_text()) or {}
    except OSError:
        return "?"
    data = cfg.get("data") or {}
    return str(cfg.get("feature") or (data.get("init_args") or {}).get("feature") or "?")


def table_clusters(bench: Benchmark, methods: Sequence[str]) -> Table:
    """Table 8 shape: cluster classifiers (results.json with ``per_cluster``)."""
    cols = ["method", "feature vector", "F1-macro per cluster", "F1-macro per detection"]
    csv_cols = ["method", "feature", "f1_cluster_mean", "f1_cluster_std", "f1_detection_mean", "f1_detection_std"]
    t = Table("table_8", "Table 8: cluster classifiers by feature vector", cols, csv_cols)
    for method in methods:
        runs = [r for r in bench.runs_of(method) if isinstance(r.doc.get("per_cluster"), dict)]
        if not runs:
            continue
        cluster = _stat(runs, lambda r: float(r.doc["per_cluster"]["f1_macro"]))
        detection = _stat(runs, lambda r: r.metric("f1_macro"))
        feature = _feature_of(runs[0])
        t.rows.append([method, feature, _fmt(cluster[0], cluster[1]), _fmt(detection[0], detection[1])])
        t.csv_rows.append([method, feature, cluster[0], cluster[1], detection[0], detection[1]])
    if not t.rows:
        t.note = "skipped: no cluster classifier run (a results.json with per_cluster scores) in this benchmark"
    return t


def table_paired(bench: Benchmark, methods: Sequence[str]) -> Table:
    """Each method against radar_dgcnn over the same (fold, seed) pairs (module docstring)."""
    from scipy.stats import ttest_rel

    cols = ["method", "pairs (fold, seed)", f"F1 − {REFERENCE} (mean)", "std of differences", "paired t"]
    cols.append("p (two-sided)")
    csv_cols = ["method", "pairs", "mean_difference", "std_difference", "t", "p"]
    title = f"Paired comparison with {REFERENCE}: F1-macro per fold and seed"
    t = Table("paired_vs_radar_dgcnn", title, cols, csv_cols)
    if not bench.runs_of(REFERENCE):
        t.note = f"skipped: {REFERENCE} has no finished run to compare with"
        return t
    ref = run_scores(bench.runs_of(REFERENCE), lambda r: r.metric("f1_macro"))
    for method in methods:
        if method == REFERENCE or not bench.runs_of(method):
            continue
        own = run_scores(bench.runs_of(method), lambda r: r.metric("f1_macro"))
        pairs = sorted((key for key in own if key in ref), key=lambda key: (-1 if key[0] is None else key[0], key[1]))
        a, b = [own[key] for key in pairs], [ref[key] for key in pairs]
        diff_mean, diff_std, n = mean_std([x - y for x, y in zip(a, b)])
        stat, p = (math.nan, math.nan)
        if n > 1 and diff_std > 1e-9:  # identical differences (up to rounding): no t statistic
            result = ttest_rel(a, b)
            stat, p = float(result.statistic), float(result.pvalue)
        t.rows.append(
            [
                method,
                str(n),
                f"{diff_mean:+.3f}",
                "n/a" if math.isnan(diff_std) else f"{diff_std:.3f}",
                "n/a" if math.isnan(stat) else f"{stat:.2f}",
                "n/a" if math.isnan(p) else f"{p:.3f}",
            ]
        )
        t.csv_rows.append([method, n, diff_mean, diff_std, stat, p])
    if not t.rows:
        t.note = f"skipped: no other method to compare with {REFERENCE}"
    return t


def table_runs(bench: Benchmark) -> Table:
    cols = ["method", "fold", "seed", *(LABELS[m] for m in METRICS), "detections"]
    csv_cols = ["method", "fold", "seed", *METRICS, "num_detections", "run_dir"]
    t = Table("fold_scores", "Every run's test scores", cols, csv_cols)
    for r in bench.runs:
        fold = "official" if r.fold is None else str(r.fold)
        t.rows.append(
            [r.method, fold, str(r.seed), *(f"{r.metric(m):.4f}" for m in METRICS), str(r.doc.get("num_detections"))]
        )
        t.csv_rows.append(
            [r.method, fold, r.seed, *(r.metric(m) for m in METRICS), r.doc.get("num_detections"), str(r.run_dir)]
        )
    return t


def write_tables(out: str | Path, measure_complexity: bool = True) -> list[Path]:
    """Write every table (CSV + ``tables.md``) and plot of the benchmark in ``out``; returns the paths."""
    from radar_pyg.benchmark import plots

    bench = load_runs(out)
    out = Path(out)
    methods = bench.methods
    complexity = {}
    if measure_complexity:
        from radar_pyg.benchmark.complexity import complexity_of_methods

        complexity = complexity_of_methods(bench)
    tables = [
        table_scores(bench, methods),
        table_complexity(bench, methods, complexity),
        table_ablation(bench, methods),
        table_clusters(bench, methods),
        table_paired(bench, methods),
        table_runs(bench),
    ]
    header = header_lines(bench)
    paths = [t.write_csv(out, header) for t in tables]
    md = ["# Benchmark tables", "", *(f"- {line}" for line in header), ""]
    md += [t.markdown() for t in tables]
    figures = plots.write_plots(bench, out)
    md += ["## Figures", "", *(f"- `{Path(p).name}`" for p in figures), ""]
    (out / "tables.md").write_text("\n".join(md))
    return [out / "tables.md", *paths, *map(Path, figures)]


if __name__ == "__main__":
    import sys

    for written in write_tables(sys.argv[1] if len(sys.argv) > 1 else "."):
        print(f"wrote {written}")
