"""``python -m radar_pyg.cluster``: fit a non-gradient cluster classifier, test it, write the reports.

    python -m radar_pyg.cluster --config experiments/clustering/zhao_svm_rbf_fv1.yaml [--run.threads 1]

Why a sibling of ``python -m radar_pyg.fit``: LightningCLI builds a LightningModule, a
Trainer and an optimiser and runs epochs of gradient steps; a scikit-learn SVM or forest is
fitted once, in one call, on the whole train split's cluster feature matrix, and has no
optimiser, epochs or checkpoint hooks. This entry point keeps what matters for comparing
numbers: the same jsonargparse YAML composition (``data: ../data/sim_default.yaml``, the
shared pieces read relative to the file naming them, ``--print_config``, command-line
overrides), the same :class:`~radar_pyg.data.RadarDataModule` (splits by sequence, the
built-in validation drives, the class mapping, the cached windows), the same metric code
and the same run folder (:mod:`radar_pyg.run.run_dir`): ``results.json``,
``predictions.csv``, ``confusion_matrix.png``, ``bev.png`` (clusters drawn), ``config.yaml``
and ``model.pkl`` (the fitted pipeline, pickled). The GCN cluster classifiers, which train by
gradient steps, run through ``python -m radar_pyg.fit`` (:mod:`radar_pyg.clustering.lit`).

Steps: cluster every full window of train / val / test (:func:`radar_pyg.clustering.cluster_split`,
cached), compute the feature vector (``feature``: ``fv1``, ``fv2``, ``mean_fe``), for a
sequence classifier (``history > 1``, the LSTM) follow each cluster back through the
preceding windows (:mod:`radar_pyg.clustering.follow`), fit on the train clusters (their
majority class; class weights ``class_weighting`` from their counts), score validation and
test per cluster and per detection (:mod:`radar_pyg.clustering.scoring`).
"""

from __future__ import annotations

import os
import pickle
import sys
import time
from typing import Any, Literal, Optional

from radar_pyg.run.console import fail, format_elapsed, say

__all__ = ["build_parser", "main"]


def build_parser():
    from jsonargparse import ActionConfigFile, ArgumentParser
    from sklearn.base import ClassifierMixin

    from radar_pyg.data import RadarDataModule
    from radar_pyg.transforms.cluster import ClusterDetections

    parser = ArgumentParser(prog="python -m radar_pyg.cluster", description=__doc__.split("\n")[0], exit_on_error=False)
    parser.add_argument("--config", action=ActionConfigFile, help="a YAML file of these options")
    parser.add_argument("--seed", type=int, default=0, help="random_state of the classifier when it takes one")
    parser.add_subclass_arguments(RadarDataModule, "data", required=False)
    parser.set_defaults({"data": {"class_path": "radar_pyg.data.RadarDataModule"}})
    parser.add_subclass_arguments(ClusterDetections, "clustering", required=False)
    parser.set_defaults({"clustering": {"class_path": "radar_pyg.transforms.ClusterDetections"}})
    parser.add_argument(
        "--feature", type=Literal["fv1", "fv2", "mean_fe"], default="fv1", help="cluster feature vector"
    )
    parser.add_argument("--history", type=int, default=1, help="windows per cluster sequence (LSTM: 8; 1: none)")
    parser.add_argument("--follow_gate", type=float, default=2.0, help="m: farthest centroid match of the follower")
    parser.add_subclass_arguments(ClassifierMixin, "classifier", required=True)
    parser.add_argument("--scale", type=bool, default=True, help="StandardScaler before the classifier")
    parser.add_argument(
        "--class_weighting", type=Literal["eq5.1", "balanced", "none"], default="eq5.1", help="class weights"
    )
    parser.add_argument("--run.root", type=str, default="runs", help="folder holding all run folders")
    parser.add_argument("--run.name", type=Optional[str], default=None, help="experiment name (default: config stem)")
    parser.add_argument("--run.version", type=Optional[str], default=None, help="run folder name (default: timestamp)")
    parser.add_argument("--run.bev_window", type=Optional[str], default=None, help="SEQUENCE:INDEX of bev.png")
    parser.add_argument("--run.threads", type=Optional[int], default=None, help="torch / BLAS threads")
    return parser


def _set_threads(threads: Optional[int]) -> None:
    if threads is None:
        return
    if threads < 1:
        fail(f"--run.threads {threads}: must be >= 1 (or null)")
    import torch

    torch.set_num_threads(threads)
    os.environ["OMP_NUM_THREADS"] = str(threads)
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(threads)
    except ImportError:
        pass


def _with_seed(classifier, seed: int):
    if "random_state" in classifier.get_params():
        classifier.set_params(random_state=seed)
    return classifier


def run(cfg, argv: list[str]) -> dict:
    """Fit, validate and test the configured pipeline (``cfg``: the parsed namespace)."""
    from radar_pyg.clustering import cluster_split, sequences_of_split
    from radar_pyg.clustering.classifiers import class_weight_dict, make_pipeline, predict_with_confidence
    from radar_pyg.clustering.scoring import detection_predictions, score, write_cluster_reports
    from radar_pyg.run.run_dir import claim_run_dir, experiment_name, plan_run

    started = time.monotonic()
    parser = build_parser()
    init = parser.instantiate(cfg)
    dm, clusterer, classifier = init.data, init.clustering, _with_seed(init.classifier, cfg.seed)
    name = experiment_name(cfg.run.name, [str(c) for c in (cfg.get("config") or [])], "cluster")
    plan = plan_run("fit", cfg.run.root, name, cfg.run.version)
    run_dir = claim_run_dir(plan)  # a new folder of its own, even beside a run started the same second
    say(f"run folder: {run_dir}")
    parser.save(cfg, os.path.join(run_dir, "config.yaml"), overwrite=True, skip_validation=True, multifile=False)
    dm.prepare_data()
    dm.setup()
    velocity = dm.velocity
    splits = {}
    for split in ("train", "val", "test"):
        t0 = time.monotonic()
        splits[split] = cluster_split(dm.dataset, dm.splits[split], clusterer, cfg.feature, dm.num_classes, velocity)
        s = splits[split]
        say(
            f"{split}: {len(s.windows)} windows, {s.num_detections} detections, {s.num_clusters} clusters "
            f"({time.monotonic() - t0:.1f} s)"
        )
    inputs = {k: s.features for k, s in splits.items()}
    if cfg.history > 1:
        for k, s in splits.items():
            inputs[k] = sequences_of_split(dm, s, cfg.history, cfg.follow_gate)
    train = splits["train"]
    if train.num_clusters == 0:
        fail(f"the train split has no cluster (clustering: {clusterer}); lower clustering.min_samples or raise eps")
    weights = class_weight_dict(train.label, dm.num_classes, cfg.class_weighting)
    model = make_pipeline(classifier, scale=cfg.scale and cfg.history <= 1, class_weight=weights)
    t0 = time.monotonic()
    model.fit(inputs["train"], train.label)
    fit_s = time.monotonic() - t0
    say(f"fitted {type(classifier).__name__} on {train.num_clusters} train clusters in {format_elapsed(fit_s)}")
    with open(os.path.join(run_dir, "model.pkl"), "wb") as fh:
        pickle.dump(model, fh)
    static = dm.static_class
    val_doc: dict[str, Any] = {}
    if splits["val"].num_clusters or splits["val"].windows:
        pred, conf = predict_with_confidence(model, inputs["val"])
        rows = detection_predictions(splits["val"], pred, static, conf)
        val_doc = {
            "per_cluster": score(pred, splits["val"].label, dm.class_names),
            "per_detection": score(rows["y_pred"], rows["y_true"], dm.class_names),
        }
        say(
            f"validation: F1-macro per cluster {val_doc['per_cluster']['f1_macro']:.4f}, "
            f"per detection {val_doc['per_detection']['f1_macro']:.4f}"
        )
    test = splits["test"]
    t0 = time.monotonic()
    pred, conf = predict_with_confidence(model, inputs["test"])
    predict_s = time.monotonic() - t0
    bev = None
    if cfg.run.bev_window:
        sequence, _, index = cfg.run.bev_window.rpartition(":")
        bev = (sequence, int(index))
    doc = write_cluster_reports(
        run_dir,
        test,
        pred,
        dm.class_names,
        static,
        cluster_confidence=conf,
        bev_window=bev,
        experiment=plan.experiment,
        subcommand="cluster",
        command=" ".join(["python -m radar_pyg.cluster", *argv]),
        clusterer=repr(clusterer),
        feature=cfg.feature,
        classifier=repr(model),
        validation=val_doc,
        train_clusters=train.num_clusters,
        fit_seconds=fit_s,
        predict_seconds=predict_s,
    )
    from radar_pyg.run.test_reports import print_scores

    print_scores(doc)
    pc = doc["per_cluster"]
    say(f"  per cluster ({pc['count']} test clusters): F1-macro {pc['f1_macro']:.4f}, accuracy {pc['accuracy']:.4f}")
    say(f"run folder: {run_dir}")
    say(f"elapsed: {format_elapsed(time.monotonic() - started)}")
    return doc


def main(argv: Optional[list[str]] = None) -> dict | None:
    """Parse ``argv`` (default ``sys.argv[1:]``) and :func:`run`; a bad option is one ``error:`` line."""
    from jsonargparse import ArgumentError

    from radar_pyg.io.errors import DatasetFormatError

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        cfg = parser.parse_args(argv)
    except ArgumentError as error:
        fail(str(error).splitlines()[0] if str(error) else "bad arguments; see --help")
    _set_threads(cfg.run.threads)
    try:
        return run(cfg, argv)
    except DatasetFormatError as error:
        fail(str(error))
    except ValueError as error:
        fail(str(error))
