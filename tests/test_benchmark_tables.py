"""radar_pyg.benchmark.tables on hand-made results.json documents: Table 5.4 (RadGT ablation),
Table 8 (cluster classifiers), the per-class NaN convention and the paired comparison."""

from __future__ import annotations

import math
import statistics
from pathlib import Path

import pytest
import yaml

from radar_pyg.benchmark.collect import Benchmark, Run
from radar_pyg.benchmark.tables import table_ablation, table_clusters, table_paired, table_scores

NAMES = ["CAR", "PEDESTRIAN", "STATIC"]


def _doc(f1: float, per_class: list[float], matrix: list[list[int]], per_cluster: float | None = None) -> dict:
    doc = {
        "test": {"f1_macro": f1, "precision_macro": f1 + 0.1, "recall_macro": f1 - 0.1, "accuracy": 0.9},
        "class_names": NAMES,
        "per_class_f1": dict(zip(NAMES, per_class)),
        "confusion_matrix": matrix,
        "num_detections": sum(map(sum, matrix)),
    }
    if per_cluster is not None:
        doc["per_cluster"] = {"f1_macro": per_cluster}
    return doc


FULL = [[5, 1, 0], [0, 4, 1], [0, 0, 9]]
NO_CAR = [[0, 0, 0], [0, 4, 1], [0, 0, 9]]  # no CAR detection, none predicted


def _bench(tmp_path: Path, rows: dict[str, list[dict]]) -> Benchmark:
    runs = []
    for method, docs in rows.items():
        for fold, doc in enumerate(docs):
            run_dir = tmp_path / method / f"fold{fold}"
            run_dir.mkdir(parents=True)
            (run_dir / "config.yaml").write_text(yaml.safe_dump({"feature": "fv2"}))
            runs.append(Run(method, fold, 0, run_dir, doc))
    manifest = {"settings": {"methods": {m: {} for m in rows}}}
    return Benchmark(tmp_path, manifest, list(rows), runs, [])


def test_ablation_rows_and_per_class_means(tmp_path):
    bench = _bench(
        tmp_path,
        {
            "radar_dgcnn": [_doc(0.5, [0.2, 0.4, 0.9], FULL), _doc(0.6, [0.0, 0.5, 0.95], NO_CAR)],
            "radgt": [_doc(0.7, [0.3, 0.6, 0.9], FULL), _doc(0.8, [0.4, 0.7, 0.97], FULL)],
            "dgcnn": [_doc(0.4, [0.1, 0.3, 0.9], FULL), _doc(0.45, [0.1, 0.3, 0.9], FULL)],
        },
    )
    t = table_ablation(bench, bench.methods)
    assert [r[:3] for r in t.csv_rows] == [["radar_dgcnn", False, False], ["radgt", True, True]]  # dgcnn: no row
    cols = t.csv_columns
    dg, rg = t.csv_rows
    assert math.isnan(dg[cols.index("f1_CAR_std")]) and dg[cols.index("f1_CAR_mean")] == pytest.approx(0.2)
    assert rg[cols.index("f1_CAR_mean")] == pytest.approx(0.35)  # both folds saw CAR
    assert rg[cols.index("f1_CAR_std")] == pytest.approx(statistics.stdev([0.3, 0.4]))
    assert dg[cols.index("f1_macro_mean")] == pytest.approx(0.55)
    scores = table_scores(bench, bench.methods)
    row = scores.csv_rows[0]
    assert row[scores.csv_columns.index("f1_CAR_mean")] == pytest.approx(0.2)  # fold 1 left out, not a 0
    paired = {r[0]: r for r in table_paired(bench, bench.methods).csv_rows}
    assert paired["radgt"][2] == pytest.approx(0.2) and paired["radgt"][3] == pytest.approx(0.0, abs=1e-12)
    assert paired["dgcnn"][2] == pytest.approx(statistics.mean([-0.1, -0.15]))
    assert paired["dgcnn"][3] == pytest.approx(statistics.stdev([-0.1, -0.15]))
    assert math.isnan(paired["radgt"][4])  # no spread: no t statistic


def test_paired_comparison_pairs_runs_by_fold_and_seed(tmp_path):
    """On the official split (fold None) the pairs are the seeds both methods ran; a seed one
    method lacks is left out, and the spread is that of the per-seed differences."""
    scores = {"radar_dgcnn": {0: 0.50, 1: 0.60, 2: 0.55}, "radgt": {0: 0.52, 1: 0.61, 2: 0.59, 3: 0.9}}
    runs = []
    for method, by_seed in scores.items():
        for seed, f1 in by_seed.items():
            run_dir = tmp_path / method / f"seed{seed}"
            run_dir.mkdir(parents=True)
            runs.append(Run(method, None, seed, run_dir, _doc(f1, [0.2, 0.4, 0.9], FULL)))
    bench = Benchmark(tmp_path, {"settings": {"methods": {}}}, list(scores), runs, [])
    (row,) = table_paired(bench, bench.methods).csv_rows
    diffs = [0.02, 0.01, 0.04]  # seeds 0-2; radgt's seed 3 has no partner
    assert row[0] == "radgt" and row[1] == 3
    assert row[2] == pytest.approx(statistics.mean(diffs)) and row[3] == pytest.approx(statistics.stdev(diffs))
    assert row[4] == pytest.approx(statistics.mean(diffs) / (statistics.stdev(diffs) / math.sqrt(3)))


def test_cluster_table_reads_per_cluster_scores_and_skips_without(tmp_path):
    bench = _bench(
        tmp_path,
        {
            "radar_dgcnn": [_doc(0.5, [0.2, 0.4, 0.9], FULL)],
            "schumann_lstm": [_doc(0.3, [0.1, 0.2, 0.9], FULL, 0.8), _doc(0.35, [0.1, 0.2, 0.9], FULL, 0.9)],
        },
    )
    t = table_clusters(bench, bench.methods)
    assert t.note is None and [r[:2] for r in t.csv_rows] == [["schumann_lstm", "fv2"]]
    assert t.csv_rows[0][2] == pytest.approx(0.85) and t.csv_rows[0][3] == pytest.approx(statistics.stdev([0.8, 0.9]))
    assert t.csv_rows[0][4] == pytest.approx(0.325)
    none = table_clusters(_bench(tmp_path / "b", {"radar_dgcnn": [_doc(0.5, [0.2, 0.4, 0.9], FULL)]}), ["radar_dgcnn"])
    assert none.note.startswith("skipped") and "skipped" in none.markdown()
    no_ablation = table_ablation(_bench(tmp_path / "c", {"dgcnn": [_doc(0.5, [0.2, 0.4, 0.9], FULL)]}), ["dgcnn"])
    assert no_ablation.note.startswith("skipped: no RadGT")
