"""Where the jobs run: local processes, or an existing launcher (submitit: SLURM or local).

A launcher's ``submit(fn, *args)`` returns a handle with ``done()`` and ``result()``
(a ``concurrent.futures.Future`` or a ``submitit.Job``); ``fn`` is
:func:`radar_pyg.benchmark.jobs.run_command`, which runs the job's command as a subprocess.

* ``local`` (:class:`LocalLauncher`): a ``concurrent.futures.ThreadPoolExecutor`` of ``jobs``
  workers, each waiting on its job's process: ``jobs`` processes at a time on this machine.
* ``submitit`` (:func:`submitit_launcher`): ``submitit.AutoExecutor`` (SLURM where ``sbatch``
  exists, else its local executor; ``cluster="local"`` forces that, as the tests do): each job
  is a SLURM job of ``nodes`` nodes with ``tasks_per_node`` tasks (processes) each, every task
  with ``cpus_per_task`` cores, and ``gpus_per_node`` GPUs per node. A job of several tasks is
  one DDP fit with one rank per task, the way Lightning runs on SLURM: ``srun`` starts the
  tasks, each runs :func:`~radar_pyg.benchmark.jobs.run_command`, whose ``python -m
  radar_pyg.fit`` finds its rank in SLURM's variables (Lightning's ``SLURMEnvironment``); the
  runner gives the fit ``--trainer.num_nodes nodes --trainer.devices tasks_per_node
  --trainer.strategy ddp`` (:func:`radar_pyg.benchmark.runner.ddp_overrides`), which Lightning
  checks against SLURM's. Under the local executor the tasks are processes of this machine
  (one node), joined by ``MASTER_ADDR`` / ``WORLD_SIZE`` / ``LOCAL_RANK``
  (:func:`~radar_pyg.benchmark.jobs.task_rank`). Optional dependency: ``pip install -e ".[slurm]"``.
"""

from __future__ import annotations

import concurrent.futures
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

from radar_pyg.benchmark.methods import BenchmarkError


class LocalLauncher:
    """``jobs`` job processes at a time on this machine (module docstring)."""

    name = "local"

    def __init__(self, jobs: int) -> None:
        self.pool = concurrent.futures.ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="benchmark-job")

    def submit(self, fn: Callable, *args: Any):
        return self.pool.submit(fn, *args)

    def cancel_queued(self) -> None:
        """Cancel the jobs that have not started (before the running ones are stopped)."""
        self.pool.shutdown(wait=False, cancel_futures=True)

    def shutdown(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class SubmititLauncher:
    """Jobs handed to a ``submitit`` executor (module docstring)."""

    name = "submitit"

    def __init__(self, executor: Any) -> None:
        self.executor = executor

    def submit(self, fn: Callable, *args: Any):
        return self.executor.submit(fn, *args)

    def shutdown(self) -> None:
        pass


def check_distribution(launcher: str, nodes: int, tasks_per_node: int, overrides: Sequence[str]) -> None:
    """Nodes and tasks per job need submitit; with several tasks the runner owns the DDP trainer
    options (:func:`distributed_overrides`). A :class:`BenchmarkError` otherwise."""
    for option, value in (("--nodes_per_job", nodes), ("--tasks_per_node", tasks_per_node)):
        if value < 1:
            raise BenchmarkError(f"{option} {value}: must be >= 1")
    if launcher == "local" and nodes * tasks_per_node > 1:
        raise BenchmarkError(
            f"--nodes_per_job {nodes} / --tasks_per_node {tasks_per_node}: jobs of several tasks need "
            "--launcher submitit (a local job trains with DDP by --trainer.devices N --trainer.strategy ddp)"
        )
    if nodes * tasks_per_node > 1:
        for arg in overrides:
            opt = str(arg).split("=", 1)[0]
            if opt in ("--trainer.num_nodes", "--trainer.devices", "--trainer.accelerator"):
                raise BenchmarkError(
                    f"{opt}: set by the runner for jobs of several tasks (from --nodes_per_job, "
                    "--tasks_per_node, --gpus_per_job)"
                )


def distributed_overrides(
    nodes: int, tasks_per_node: int, gpus_per_node: int, overrides: Sequence[str] = ()
) -> list[str]:
    """The trainer options of a DDP fit over a job's ``nodes`` x ``tasks_per_node`` tasks (none
    for one task): ``--trainer.num_nodes``, ``--trainer.devices`` (Lightning checks them against
    SLURM's ``--nodes`` / ``--ntasks-per-node``), ``--trainer.accelerator`` (gpu with GPUs, else
    cpu) and ``--trainer.strategy ddp`` unless ``overrides`` name a strategy."""
    if nodes * tasks_per_node == 1:
        return []
    args = ["--trainer.num_nodes", str(nodes), "--trainer.devices", str(tasks_per_node)]
    args += ["--trainer.accelerator", "gpu" if gpus_per_node else "cpu"]
    if not any(str(a).split("=", 1)[0] == "--trainer.strategy" for a in overrides):
        args += ["--trainer.strategy", "ddp"]
    return args


def task_results(handle: Any) -> list[dict]:
    """The results of every task of a finished job, task 0 first (a submitit job of several
    tasks has ``results()``; a Future or a one-task job one ``result()``)."""
    if getattr(handle, "num_tasks", 1) > 1:
        return list(handle.results())
    return [handle.result()]


def submitit_parameters(
    cpus_per_task: int,
    timeout_min: int,
    gpus_per_node: int = 0,
    nodes: int = 1,
    tasks_per_node: int = 1,
    partition: Optional[str] = None,
) -> dict[str, Any]:
    """The ``AutoExecutor.update_parameters`` of a job (module docstring): ``nodes`` x
    ``tasks_per_node`` tasks of ``cpus_per_task`` cores, ``gpus_per_node`` GPUs a node."""
    params: dict[str, Any] = {"timeout_min": timeout_min, "cpus_per_task": cpus_per_task, "name": "radar_pyg"}
    if nodes > 1:
        params["nodes"] = nodes
    if tasks_per_node > 1:
        params["tasks_per_node"] = tasks_per_node
    if gpus_per_node:
        params["gpus_per_node"] = gpus_per_node
    if partition:
        params["slurm_partition"] = partition
    return params


def submitit_launcher(
    folder: str | Path,
    cpus_per_task: int,
    timeout_min: int,
    gpus_per_node: int = 0,
    partition: Optional[str] = None,
    cluster: Optional[str] = None,
    nodes: int = 1,
    tasks_per_node: int = 1,
) -> SubmititLauncher:
    """A :class:`SubmititLauncher` on ``submitit.AutoExecutor(folder, cluster)`` with
    :func:`submitit_parameters`; a missing submitit is a :class:`BenchmarkError` naming the extra
    to install."""
    try:
        import submitit
    except ImportError:
        raise BenchmarkError(
            "--launcher submitit: submitit is not installed; pip install -e '.[slurm]' (or use --launcher local)"
        ) from None
    executor = submitit.AutoExecutor(folder=str(folder), cluster=cluster)
    if nodes > 1 and executor.cluster == "local":
        raise BenchmarkError(
            f"--nodes_per_job {nodes}: submitit found no SLURM here (its local executor runs on one node); "
            "run on a SLURM login node or use --nodes_per_job 1"
        )
    executor.update_parameters(
        **submitit_parameters(cpus_per_task, timeout_min, gpus_per_node, nodes, tasks_per_node, partition)
    )
    return SubmititLauncher(executor)
