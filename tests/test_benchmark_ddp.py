"""Benchmark jobs of several tasks: one DDP fit over ``--nodes_per_job`` x ``--tasks_per_node``
ranks, one process per task, as submitit starts them on SLURM (``srun``: one task per node here,
two "nodes" emulated by two processes with SLURM's variables) and with its local executor
(two tasks on this machine). Every test is a real ``python -m radar_pyg.fit`` over gloo on CPU.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from fixtures_cli import read_csv, write_bench_experiments
from radar_pyg.benchmark.cli import parse_spec
from radar_pyg.benchmark.launchers import distributed_overrides, submitit_parameters
from radar_pyg.benchmark.methods import BenchmarkError
from radar_pyg.benchmark.runner import check_inputs, run_benchmark

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ddp_bench(tmp_path_factory):
    base = tmp_path_factory.mktemp("bench_ddp")
    _, experiments = write_bench_experiments(base, {"radar_dgcnn": {}}, max_epochs=1)
    argv = ["--methods", "radar_dgcnn", "--experiments", str(experiments), "--folds", "2", "--seeds", "0"]
    argv += ["--cpus", "1", "--launcher", "submitit", "--timeout_min", "10"]
    return {"base": base, "argv": argv}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_parameters_and_trainer_options_of_a_job_of_several_tasks():
    params = submitit_parameters(cpus_per_task=8, timeout_min=60, gpus_per_node=4, nodes=2, tasks_per_node=4)
    assert params == {
        "timeout_min": 60,
        "cpus_per_task": 8,
        "name": "radar_pyg",
        "nodes": 2,
        "tasks_per_node": 4,
        "gpus_per_node": 4,
    }
    assert distributed_overrides(2, 4, 4) == [
        "--trainer.num_nodes",
        "2",
        "--trainer.devices",
        "4",
        "--trainer.accelerator",
        "gpu",
        "--trainer.strategy",
        "ddp",
    ]
    assert distributed_overrides(1, 1, 1) == []  # one task: the fit's own trainer options
    # a strategy the user chose is kept
    assert "ddp" not in distributed_overrides(2, 1, 0, ["--trainer.strategy=ddp_find_unused_parameters_true"])


def test_several_tasks_need_submitit_and_own_the_trainer_devices(ddp_bench):
    local = [a if a != "submitit" else "local" for a in ddp_bench["argv"]]
    with pytest.raises(BenchmarkError, match="--launcher submitit"):
        run_benchmark(parse_spec([*local, "--out", str(ddp_bench["base"] / "x"), "--nodes_per_job", "2"]))
    spec = parse_spec([*ddp_bench["argv"], "--out", str(ddp_bench["base"] / "x"), "--nodes_per_job", "2"])
    spec.overrides = ["--trainer.devices", "3"]
    with pytest.raises(BenchmarkError, match="--trainer.devices: set by the runner"):
        run_benchmark(spec)
    assert not (ddp_bench["base"] / "x").exists()  # refused before anything is written
    from radar_pyg.benchmark.manifest import check_same_settings

    one = parse_spec([*ddp_bench["argv"], "--out", "/x"]).settings()
    assert "ranks" not in one  # one rank a job: the settings of earlier folders
    two = {"settings": parse_spec([*ddp_bench["argv"], "--out", "/x", "--nodes_per_job", "2"]).settings()}
    assert two["settings"]["ranks"] == {"nodes": 2, "tasks_per_node": 1}
    with pytest.raises(BenchmarkError, match="ranks="):  # a folder's jobs all train with the same ranks
        check_same_settings("/x", {"settings": one}, two)


def test_two_node_job_under_srun_is_one_ddp_fit_with_a_log_per_rank(ddp_bench):
    """What ``srun`` gives each task of ``--nodes 2 --ntasks-per-node 1``: the job's command run
    by :func:`run_command` in both tasks joins one gloo group through Lightning's SLURMEnvironment."""
    out = ddp_bench["base"] / "srun"
    spec = parse_spec([*ddp_bench["argv"], "--out", str(out), "--nodes_per_job", "2"])
    check_inputs(spec, prepare=True)  # the data processed once, as the local runner does
    job = spec.job_list()[0]
    cmd = job.command(spec.data, spec.job_overrides(job.method), spec.threads, spec.split_seed, False)
    joined = " ".join(cmd)
    assert "--trainer.num_nodes 2 --trainer.devices 1 --trainer.accelerator cpu --trainer.strategy ddp" in joined
    slurm = {
        "SLURM_JOB_ID": "4242",
        "SLURM_JOB_NAME": "radar_pyg",
        "SLURM_NTASKS": "2",
        "SLURM_NTASKS_PER_NODE": "1",
        "SLURM_NNODES": "2",
        "SLURM_NODELIST": "127.0.0.1",
        "SLURM_LOCALID": "0",
        "MASTER_PORT": str(_free_port()),
    }
    from radar_pyg.benchmark.jobs import job_environment

    runner = (
        "import json, sys; from radar_pyg.benchmark.jobs import run_command; "
        "print(json.dumps(run_command(json.loads(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3]), sys.argv[4])))"
    )
    env_changes = json.dumps(job_environment(spec.threads))
    procs = []
    for rank in (0, 1):
        env = {**os.environ, **slurm, "SLURM_PROCID": str(rank), "SLURM_NODEID": str(rank), "PYTHONPATH": str(REPO)}
        env.pop("RADAR_PYG_RUN_DIR", None)
        args = [sys.executable, "-c", runner, json.dumps(cmd), str(job.log), env_changes, str(REPO)]
        procs.append(subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    results = []
    for proc in procs:
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, stderr[-2000:]
        results.append(json.loads(stdout.strip().splitlines()[-1]))
    logs = [Path(job.log), Path(job.log).with_suffix(".rank1.log")]
    assert [r["rank"] for r in results] == [0, 1]
    assert all(r["returncode"] == 0 for r in results), [p.read_text()[-2000:] for p in logs]
    text = [p.read_text() for p in logs]
    assert "GLOBAL_RANK: 0, MEMBER: 1/2" in text[0] and "GLOBAL_RANK: 1, MEMBER: 2/2" in text[1]
    assert "Starting with 2 processes" in text[0]
    # one run folder, written by rank 0: trained over both ranks, tested on one device
    scores = json.loads((job.run_dir / "results.json").read_text())
    rows = read_csv(job.run_dir / "predictions.csv")
    assert len({(r["sequence"], r["window"], r["det_index"]) for r in rows}) == len(rows) == scores["num_detections"]
    assert list(job.run_dir.parent.iterdir()) == [job.run_dir]


def test_submitit_local_executor_runs_a_two_task_job_as_one_ddp_fit(ddp_bench):
    pytest.importorskip("submitit")
    out = ddp_bench["base"] / "local2"
    spec = parse_spec([*ddp_bench["argv"], "--out", str(out), "--tasks_per_node", "2", "--folds", "official"])
    spec.submitit_cluster, spec.tables = "local", False
    job_keys = [j.key for j in spec.job_list()]
    manifest = run_benchmark(spec)
    for key in job_keys:
        entry = manifest["jobs"][key]
        assert entry["status"] == "done", entry
        log = Path(entry["log"])
        assert "Starting with 2 processes" in log.read_text()
        assert "GLOBAL_RANK: 1, MEMBER: 2/2" in log.with_suffix(".rank1.log").read_text()
        assert (Path(entry["run_dir"]) / "results.json").is_file()


def test_local_jobs_inside_a_slurm_allocation_are_not_taken_for_srun_tasks(tmp_path, monkeypatch):
    """The local launcher run inside ``salloc --ntasks-per-node 4``: its jobs are plain processes;
    Lightning's own SLURMEnvironment.detect() is the oracle (True would make a fit with
    devices=1 fail against the allocation's 4 tasks)."""
    from radar_pyg.benchmark.jobs import job_environment, run_command

    for key, value in {
        "SLURM_NTASKS": "4",
        "SLURM_NTASKS_PER_NODE": "4",
        "SLURM_PROCID": "2",
        "SLURM_JOB_NAME": "x",
    }.items():
        monkeypatch.setenv(key, value)
    probe = [
        sys.executable,
        "-c",
        "from lightning.fabric.plugins.environments import SLURMEnvironment as S; print(S.detect())",
    ]
    local = run_command(probe, str(tmp_path / "local.log"), job_environment(1, local=True), str(REPO), True, False)
    assert local["rank"] == 0 and local["last_line"] == "False"
    assert (tmp_path / "local.log").is_file()  # rank 0's log, though SLURM_PROCID is 2
    srun = run_command(probe, str(tmp_path / "task.log"), job_environment(1), str(REPO))  # a submitit task
    assert srun["rank"] == 2 and srun["last_line"] == "True"
    assert (tmp_path / "task.rank2.log").is_file()
