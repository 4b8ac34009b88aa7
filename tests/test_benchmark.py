"""python -m radar_pyg.benchmark: a two-method, two-fold run on a tiny dataset completes, resumes
without redoing finished jobs, hands jobs to submitit, and its tables agree with the runs' results.json.

The dataset is the hand-made RadarScenes fixture (4 sequences of 3 s, 6 windows each); the two
"methods" are tiny DGCNN configs named radar_dgcnn (radius first graph) and dgcnn (kNN), so the
paired comparison against radar_dgcnn is exercised. Every job is a real ``python -m radar_pyg.fit``.
"""

from __future__ import annotations

import calendar
import csv
import json
import math
import statistics
import time
from pathlib import Path

import pytest
import yaml

from fixtures_cli import BENCH_SEQUENCES as SEQUENCES
from fixtures_cli import write_bench_experiments
from radar_pyg.benchmark.cli import main, parse_spec
from radar_pyg.benchmark.methods import CLUSTER, FIT, BenchmarkError, data_override, resolve_method
from radar_pyg.benchmark.runner import run_benchmark


@pytest.fixture(scope="module")
def tiny_bench(tmp_path_factory):
    base = tmp_path_factory.mktemp("bench")
    methods = {"radar_dgcnn": {"first_graph": "radius"}, "dgcnn": {"first_graph": "knn"}}
    root, experiments = write_bench_experiments(base, methods)
    out = base / "out"
    argv = ["--methods", "radar_dgcnn,dgcnn", "--experiments", str(experiments), "--folds", "2"]
    argv += ["--out", str(out), "--seeds", "0", "--jobs", "2", "--cpus", "2"]
    manifest = main(argv)
    return {"base": base, "root": root, "experiments": experiments, "out": out, "argv": argv, "manifest": manifest}


def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def _results(out: Path, method: str, fold: int) -> dict:
    return json.loads((out / "runs" / method / f"fold{fold}-seed0" / "results.json").read_text())


def test_two_methods_two_folds_complete_with_cross_validation_by_sequence(tiny_bench):
    out, manifest = tiny_bench["out"], tiny_bench["manifest"]
    jobs = manifest["jobs"]
    assert sorted(jobs) == sorted(f"{m}/fold{f}-seed0" for m in ("radar_dgcnn", "dgcnn") for f in (0, 1))
    assert all(j["status"] == "done" and j["returncode"] == 0 and j["seconds"] > 0 for j in jobs.values())
    assert manifest["settings"]["folds"] == 2 and manifest["settings"]["seeds"] == [0]
    assert manifest["machine"]["cpu_count"] and manifest["code"]["commit"] and manifest["threads_per_job"] == 1
    saved = json.loads((out / "manifest.json").read_text())
    assert saved["jobs"] == jobs
    for method in ("radar_dgcnn", "dgcnn"):  # each fold of the 4 sequences is the test fold once
        tested = []
        for fold in (0, 1):
            rows = _read_csv(out / "runs" / method / f"fold{fold}-seed0" / "predictions.csv")
            tested.append({r["sequence"] for r in rows})
        assert not tested[0] & tested[1] and tested[0] | tested[1] == set(SEQUENCES)
        cfg = yaml.safe_load((out / "runs" / method / "fold1-seed0" / "config.yaml").read_text())
        assert cfg["data"]["init_args"]["test_fold"] == 1 and cfg["seed_everything"] == 0
    # the runner processed the fresh cache before the benchmark started (its manifest's "started",
    # to the second), not the jobs (each takes seconds to start)
    started = calendar.timegm(time.strptime(manifest["started"], "%Y-%m-%dT%H:%M:%SZ"))
    metas = list((tiny_bench["base"] / "cache").rglob("meta.json"))
    assert len(metas) >= len(SEQUENCES) and all(m.stat().st_mtime < started + 1.0 for m in metas)


def test_tables_agree_with_the_runs_results_json(tiny_bench):
    out = tiny_bench["out"]
    table = {r["method"]: r for r in _read_csv(out / "table_5_1.csv")}
    for method in ("radar_dgcnn", "dgcnn"):
        docs = [_results(out, method, f) for f in (0, 1)]
        for metric in ("precision_macro", "recall_macro", "accuracy", "f1_macro"):
            values = [d["test"][metric] for d in docs]
            assert float(table[method][f"{metric}_mean"]) == pytest.approx(statistics.mean(values), abs=1e-12)
            assert float(table[method][f"{metric}_std"]) == pytest.approx(statistics.stdev(values), abs=1e-12)
        seen = [d["per_class_f1"]["PEDESTRIAN"] for d in docs]  # present in every fold
        assert float(table[method]["f1_PEDESTRIAN_mean"]) == pytest.approx(statistics.mean(seen), abs=1e-12)
        assert math.isnan(float(table[method]["f1_CAR_mean"]))  # no CAR in this data: neither true nor predicted
    paired = _read_csv(out / "paired_vs_radar_dgcnn.csv")
    diffs = [
        _results(out, "dgcnn", f)["test"]["f1_macro"] - _results(out, "radar_dgcnn", f)["test"]["f1_macro"]
        for f in (0, 1)
    ]
    assert [r["method"] for r in paired] == ["dgcnn"] and int(paired[0]["pairs"]) == 2
    assert float(paired[0]["mean_difference"]) == pytest.approx(statistics.mean(diffs), abs=1e-12)
    assert float(paired[0]["std_difference"]) == pytest.approx(statistics.stdev(diffs), abs=1e-12)
    complexity = {r["method"]: r for r in _read_csv(out / "table_5_2.csv")}
    for method in ("radar_dgcnn", "dgcnn"):
        measured = json.loads((out / "complexity" / f"{method}.json").read_text())
        assert int(complexity[method]["parameters"]) == measured["parameters"] > 0
        assert measured["windows"] == 4 and float(complexity[method]["time_ms"]) > 0
    md = (out / "tables.md").read_text()
    assert "folds: 2-fold cross-validation by sequence" in md and "skipped: no RadGT ablation" in md
    assert "skipped: no cluster classifier run" in md and "commit" in md
    for name in ("f1_per_epoch.png", "confusion_radar_dgcnn.png", "confusion_dgcnn.png", "fold_scores_box.png"):
        assert (out / name).stat().st_size > 0


def test_an_interrupted_job_resumes_from_last_ckpt_and_finished_jobs_are_skipped(tiny_bench):
    out = tiny_bench["out"]
    job = out / "runs" / "radar_dgcnn" / "fold1-seed0"
    (job / "results.json").unlink()  # interrupted after its last epoch's checkpoint, before the test
    others = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/*/results.json")}
    manifest = main(tiny_bench["argv"])
    entry = manifest["jobs"]["radar_dgcnn/fold1-seed0"]
    assert entry["status"] == "done" and entry["resumed_from"] == str(job / "checkpoints" / "last.ckpt")
    assert {k: j["status"] for k, j in manifest["jobs"].items() if k != "radar_dgcnn/fold1-seed0"} == {
        k: "skipped" for k in manifest["jobs"] if k != "radar_dgcnn/fold1-seed0"
    }
    assert {p: p.stat().st_mtime_ns for p in others} == others  # not redone
    assert f"(checkpoint {job / 'checkpoints' / 'last.ckpt'})" in Path(entry["log"]).read_text()
    epochs = [r["epoch"] for r in _read_csv(job / "metrics.csv") if r.get("train/loss_epoch")]
    assert epochs == ["0", "1"]  # every epoch once
    assert (job / "results.json").is_file()


def test_submitit_local_executor_runs_a_job(tiny_bench):
    pytest.importorskip("submitit")
    import shutil

    out = tiny_bench["out"]
    shutil.rmtree(out / "runs" / "dgcnn" / "fold1-seed0")  # lost with its checkpoints: starts afresh
    spec = parse_spec([*tiny_bench["argv"], "--launcher", "submitit", "--timeout_min", "10"])
    spec.submitit_cluster, spec.tables = "local", False
    manifest = run_benchmark(spec)
    entry = manifest["jobs"]["dgcnn/fold1-seed0"]
    assert entry["status"] == "done" and entry["resumed_from"] is None
    assert (out / "runs" / "dgcnn" / "fold1-seed0" / "results.json").is_file()
    assert list((out / "submitit").glob("*_submitted.pkl"))  # it went through submitit


def test_dry_run_lists_every_job_and_runs_none(tiny_bench, capsys):
    before = (tiny_bench["out"] / "manifest.json").read_text()
    main([*tiny_bench["argv"], "--dry_run"])
    lines = capsys.readouterr().out.splitlines()
    states = sorted(line for line in lines if not line.startswith(" "))
    assert states == sorted(f"{m}/fold{f}-seed0: done" for m in ("radar_dgcnn", "dgcnn") for f in (0, 1))
    assert (tiny_bench["out"] / "manifest.json").read_text() == before


def _one_error_line(capsys, argv) -> str:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and err[0].startswith("error: ")
    return err[0]


def test_bad_input_is_one_error_line(tiny_bench, capsys, tmp_path):
    exp = ["--experiments", str(tiny_bench["experiments"]), "--out", str(tmp_path / "o")]
    line = _one_error_line(capsys, ["--methods", "radar_dgcnn,nope", *exp])
    assert "unknown method 'nope'" in line and "radar_dgcnn" in line
    line = _one_error_line(capsys, ["--methods", "radar_dgcnn", "--folds", "5", *exp])
    assert "--folds 5:" in line and "has 4 sequences" in line
    line = _one_error_line(capsys, ["--methods", "radar_dgcnn", "--data", str(tmp_path / "nothing"), *exp])
    assert "unknown data" in line
    line = _one_error_line(capsys, ["--methods", "radar_dgcnn", "--run.version", "x", *exp])
    assert "set by the benchmark runner" in line
    argv = [a if a != "0" else "1" for a in tiny_bench["argv"]]  # --seeds 1 on the same folder
    line = _one_error_line(capsys, argv)
    assert "seeds=[0]" in line and "another --out" in line


def test_a_folder_another_runner_holds_is_refused_and_left_as_it_was(tiny_bench, capsys):
    from radar_pyg.benchmark.manifest import folder_lock

    out = tiny_bench["out"]
    before = (out / "manifest.json").read_bytes()
    with folder_lock(out):  # as a runner that is still running would hold it
        line = _one_error_line(capsys, tiny_bench["argv"])
    assert "another benchmark runner (pid" in line and "another --out" in line
    assert (out / "manifest.json").read_bytes() == before
    with folder_lock(out):  # released: the next runner takes it
        pass


def test_methods_and_data_resolve_to_configs_and_pieces(tiny_bench, tmp_path):
    m = resolve_method("radar_dgcnn", tiny_bench["experiments"])
    assert m.entry is FIT and m.data_key == "data" and m.config.endswith("radar_dgcnn.yaml")
    cluster = tmp_path / "svm.yaml"
    cluster.write_text(yaml.safe_dump({"classifier": {"class_path": "sklearn.svm.SVC"}, "data": "x.yaml"}))
    assert resolve_method(f"zhao={cluster}").entry is CLUSTER and resolve_method(f"zhao={cluster}").name == "zhao"
    wrapped = tmp_path / "gcn.yaml"
    wrapped.write_text(yaml.safe_dump({"data": {"class_path": "C", "init_args": {"windows": "w.yaml"}}}))
    assert resolve_method(str(wrapped)).data_key == "data.init_args.windows"
    shipped = resolve_method("radar_dgcnn", data_format="nuscenes")  # experiments/nuscenes/radar_dgcnn.yaml
    assert shipped.name == "radar_dgcnn" and Path(shipped.config).parent.name == "nuscenes"
    assert Path(resolve_method("radar_dgcnn", data_format="radarscenes").config).parent.name == "experiments"
    assert Path(resolve_method("dgcnn", data_format="nuscenes").config).parent.name == "experiments"  # no variant
    spec = parse_spec(["--methods", "radar_dgcnn,dgcnn", "--data", "nuscenes", "--folds", "official", "--out", "x"])
    assert [Path(m.config).parent.name for m in spec.methods] == ["nuscenes", "experiments"]
    real = data_override(str(tiny_bench["root"]))
    assert real.format == "radarscenes" and real.piece.endswith("data/radarscenes.yaml") and real.root
    assert data_override("nuscenes").piece.endswith("data/nuscenes.yaml") and data_override("radarscenes").piece is None
    with pytest.raises(BenchmarkError, match="unknown data"):
        data_override("kitti")


def test_stop_all_stops_running_jobs_and_no_queued_job_starts(tmp_path):
    import sys
    import threading

    from radar_pyg.benchmark.jobs import allow_starts, run_command, stop_all

    results = {}
    cmd = [sys.executable, "-c", "import time; print('up', flush=True); time.sleep(120)"]
    worker = threading.Thread(target=lambda: results.update(a=run_command(cmd, str(tmp_path / "a.log"), {}, ".")))
    worker.start()
    log = tmp_path / "a.log"
    for _ in range(400):  # until the process is up: its own line "up", not the "$ ..." line naming the command
        if log.exists() and "up" in log.read_text().splitlines()[1:]:
            break
        time.sleep(0.05)
    try:
        assert stop_all(grace_s=10) == 1
        worker.join(timeout=20)
        assert results["a"]["returncode"] == -15 and results["a"]["seconds"] < 60  # SIGTERM, not the sleep's end
        late = run_command(cmd, str(tmp_path / "b.log"), {}, ".")  # queued behind the stop: never starts
        assert late["returncode"] is None and late["last_line"] == "not started"
    finally:
        allow_starts()
    done = run_command([sys.executable, "-c", "print('ok')"], str(tmp_path / "c.log"), {}, ".")
    assert done["returncode"] == 0 and done["last_line"] == "ok"


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\tZ" not in state  # a zombie has ended (its new parent may not reap it at once)


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="the parent-death signal is Linux's")
def test_a_job_ends_when_its_runner_is_killed(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    from radar_pyg.benchmark.methods import REPO

    log = tmp_path / "job.log"
    job = "import os, time; print('pid', os.getpid(), flush=True); time.sleep(120)"
    runner = (
        "import sys; from radar_pyg.benchmark.jobs import run_command; "
        f"run_command([sys.executable, '-c', {job!r}], {str(log)!r}, {{}}, '.')"
    )
    proc = subprocess.Popen([sys.executable, "-c", runner], env={**os.environ, "PYTHONPATH": str(REPO)})
    pid = None
    for _ in range(600):  # until the job is up
        lines = [ln for ln in (log.read_text().splitlines() if log.exists() else []) if ln.startswith("pid ")]
        if lines:
            pid = int(lines[0].split()[1])
            break
        time.sleep(0.05)
    try:
        assert pid is not None and _alive(pid)
        proc.send_signal(signal.SIGKILL)  # no handler, no finally: only the kernel can stop the job
        proc.wait(timeout=10)
        for _ in range(200):
            if not _alive(pid):
                break
            time.sleep(0.05)
        assert not _alive(pid)
    finally:
        if pid is not None and _alive(pid):
            os.kill(pid, signal.SIGKILL)


def test_job_commands_own_the_fold_seed_and_run_folder(tmp_path):
    from radar_pyg.benchmark.jobs import Job
    from radar_pyg.benchmark.methods import DataChoice, Method
    from radar_pyg.benchmark.runner import check_overrides

    method = Method("radgt", "/x/radgt.yaml", FIT, "data")
    nus = DataChoice("nuscenes", "/x/data/nuscenes.yaml", None, "nuscenes")
    cv = Job(method, 3, 5, 7, str(tmp_path)).command(nus, ["--trainer.max_epochs", "2"], 2, 0, resume=False)
    args = cv[cv.index("-m") + 1 :]
    assert args[:5] == ["radar_pyg.fit", "--config", "/x/radgt.yaml", "--data", "/x/data/nuscenes.yaml"]
    pairs = dict(zip(args[5::2], args[6::2]))
    assert pairs["--trainer.max_epochs"] == "2" and pairs["--trainer.enable_progress_bar"] == "false"
    assert pairs["--data.init_args.test_fold"] == "3" and pairs["--data.init_args.num_folds"] == "5"
    assert (
        pairs["--seed_everything"] == "7" and pairs["--run.version"] == "fold3-seed7" and pairs["--run.threads"] == "2"
    )
    assert pairs["--run.root"] == str(tmp_path / "runs") and "--ckpt_path" not in pairs
    official = Job(method, None, None, 0, str(tmp_path))
    cmd = official.command(DataChoice("radarscenes", None, None, "radarscenes"), [], 1, 0, resume=True)
    assert "--data.init_args.test_fold" not in cmd and "--data" not in cmd
    assert cmd[-2:] == ["--ckpt_path", str(official.run_dir / "checkpoints" / "last.ckpt")]
    assert official.version == "official-seed0" and official.state() == "new"
    for owned in ("--data.init_args.test_fold", "--seed_everything", "--run.threads=3", "--ckpt_path"):
        with pytest.raises(BenchmarkError, match="set by the benchmark runner"):
            check_overrides([owned, "1"], [method])
    check_overrides(["--data.init_args.val_fraction", "0.2"], [method])  # the user's to set


def test_cluster_classifier_options_are_handed_to_the_jobs(tiny_bench, capsys):
    argv = ["--methods", "radar_dgcnn", "--experiments", str(tiny_bench["experiments"]), "--out", "/x"]
    spec = parse_spec([*argv, "--clustering.init_args.moving_only", "false", "--classifier.init_args.C", "2"])
    assert spec.overrides == ["--clustering.init_args.moving_only", "false", "--classifier.init_args.C", "2"]
    assert "unknown option" in _one_error_line(capsys, [*argv, "--featurex", "fv1"])


def test_a_config_yaml_lists_the_options_and_the_command_line_wins(tmp_path):
    from radar_pyg.benchmark.cli import build_parser, config_args

    path = tmp_path / "bench.yaml"
    doc = {"methods": ["radar_dgcnn", "dgcnn"], "folds": 3, "seeds": [0, 1], "out": "O", "dry_run": True}
    path.write_text(yaml.safe_dump({**doc, "overrides": ["--trainer.max_epochs", "2"]}))
    args, rest = build_parser().parse_known_args(config_args(["--config", str(path), "--folds", "2"]))
    assert (args.methods, args.folds, args.seeds, args.out, args.dry_run) == (
        "radar_dgcnn,dgcnn",
        "2",
        "0,1",
        "O",
        True,
    )
    assert rest == ["--trainer.max_epochs", "2"]
    path.write_text(yaml.safe_dump({"foldz": 3}))
    with pytest.raises(BenchmarkError, match="unknown key 'foldz'"):
        config_args(["--config", str(path)])
