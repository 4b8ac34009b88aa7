"""One benchmark job: one method on one fold with one seed, run as ``python -m <entry> --config ...``.

A job's run folder is ``<out>/runs/<method>/<version>/`` with ``version`` =
``fold<i>-seed<s>`` (``official-seed<s>`` for the official split), its log
``<out>/logs/<method>-<version>.log``. Its state (:meth:`Job.state`) is read from that folder:

* ``done``: ``results.json`` is there (the job tested and wrote its reports): skipped;
* ``resume``: ``checkpoints/last.ckpt`` is there (an interrupted fit; ``last.ckpt`` is written
  after every epoch by :class:`radar_pyg.run.RadarCLI`): rerun with ``--ckpt_path`` that file,
  so Lightning restores the epoch, optimiser and schedule and goes on;
* ``new``: otherwise (a folder without a checkpoint is removed first, so no half-written
  ``metrics.csv`` is appended to).

The command is a subprocess so that jobs stay independent (their own process, threads and
seed) and any launcher can take them (:mod:`radar_pyg.benchmark.launchers`).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

from radar_pyg.benchmark.methods import REPO, DataChoice, Method

OFFICIAL = "official"
"""``--folds official``: the data's official split (one job per method and seed)."""


@dataclass(frozen=True)
class Job:
    """``method`` on ``fold`` (None: the official split) of ``folds`` with ``seed``; see the module docstring."""

    method: Method
    fold: Optional[int]
    folds: Optional[int]
    seed: int
    out: str

    @property
    def version(self) -> str:
        return f"{OFFICIAL if self.fold is None else f'fold{self.fold}'}-seed{self.seed}"

    @property
    def key(self) -> str:
        """``<method>/<version>``: the job's name in the manifest."""
        return f"{self.method.name}/{self.version}"

    @property
    def run_dir(self) -> Path:
        return Path(self.out) / "runs" / self.method.name / self.version

    @property
    def log(self) -> Path:
        return Path(self.out) / "logs" / f"{self.method.name}-{self.version}.log"

    @property
    def last_checkpoint(self) -> Path:
        return self.run_dir / "checkpoints" / "last.ckpt"

    def state(self) -> str:
        """``done``, ``resume`` or ``new`` (module docstring)."""
        if (self.run_dir / "results.json").is_file():
            return "done"
        if self.method.entry.resumable and self.last_checkpoint.is_file():
            return "resume"
        return "new"

    def command(
        self, data: DataChoice, overrides: Sequence[str], threads: int, split_seed: int, resume: bool
    ) -> list[str]:
        """The job's command line: the method's config, the data piece, the user's overrides,
        then the options the runner owns (fold, split seed, seed, run folder, threads)."""
        m, key = self.method, self.method.data_key
        cmd = [sys.executable, "-m", m.entry.module, "--config", m.config]
        cmd += m.entry.data_args(key, data.piece, data.root)
        cmd += [*m.entry.defaults, *overrides]
        if self.fold is not None:
            cmd += [f"--{key}.init_args.test_fold", str(self.fold), f"--{key}.init_args.num_folds", str(self.folds)]
        cmd += [f"--{key}.init_args.seed", str(split_seed), m.entry.seed_option, str(self.seed)]
        cmd += ["--run.root", str(Path(self.out) / "runs"), "--run.name", m.name, "--run.version", self.version]
        cmd += ["--run.threads", str(threads)]
        if resume:
            cmd += ["--ckpt_path", str(self.last_checkpoint)]
        return cmd


def job_environment(threads: int, local: bool = False) -> dict[str, str]:
    """What a job changes in the environment it runs in: ``OMP_NUM_THREADS`` = ``threads`` and
    this radar_pyg first on ``PYTHONPATH``. :func:`run_command` applies it to the environment of
    the process that runs the job (on a SLURM node: SLURM's own variables, ``CUDA_VISIBLE_DEVICES``).
    ``local`` (a job of the local launcher) inside a SLURM allocation: ``SLURM_JOB_NAME=bash``
    too, Lightning's switch for processes that are not ``srun`` tasks, so that its
    ``SLURMEnvironment`` does not take the allocation's task count for the job's."""
    env = {"OMP_NUM_THREADS": str(threads), "PYTHONPATH": str(REPO)}
    if local and "SLURM_NTASKS" in os.environ:
        env["SLURM_JOB_NAME"] = "bash"
    return env


def task_rank() -> tuple[int, dict[str, str]]:
    """``(rank, variables)`` of this process as a task of a job with several (DDP ranks, one
    process each; :mod:`radar_pyg.benchmark.launchers`):

    * under ``srun`` (a submitit SLURM job): ``SLURM_PROCID``, and no variables: Lightning's
      ``SLURMEnvironment`` reads SLURM's own (``SLURM_NTASKS``, ``SLURM_NODEID``, ``SLURM_LOCALID``,
      ``SLURM_NODELIST``, ``SLURM_JOB_ID``) and checks them against ``--trainer.num_nodes`` and
      ``--trainer.devices``;
    * under submitit's local executor with several tasks (one node): its global rank, and the
      variables of Lightning's ``LightningEnvironment`` for processes started by another launcher
      (``MASTER_ADDR``, ``MASTER_PORT`` from the job id, ``WORLD_SIZE``, ``NODE_RANK``, ``LOCAL_RANK``);
    * else ``(0, {})``: one process, Lightning starts any others itself.
    """
    if "SLURM_PROCID" in os.environ and "SLURM_NTASKS" in os.environ:
        return int(os.environ["SLURM_PROCID"]), {}
    if int(os.environ.get("SUBMITIT_LOCAL_NTASKS", "1")) > 1:
        import submitit

        job = submitit.JobEnvironment()
        port = 20000 + sum(map(ord, str(job.job_id))) * 7919 % 40000
        return job.global_rank, {
            "MASTER_ADDR": "127.0.0.1",
            "MASTER_PORT": str(port),
            "WORLD_SIZE": str(job.num_tasks),
            "NODE_RANK": str(job.node),
            "LOCAL_RANK": str(job.local_rank),
        }
    return 0, {}


def child_environment(updates: dict[str, str], task: dict[str, str]) -> dict[str, str]:
    """This process's environment with ``updates`` (:func:`job_environment`; ``PYTHONPATH`` put
    first) and ``task`` (:func:`task_rank`); a run folder or DDP rank of the process itself is
    not inherited."""
    env = dict(os.environ)
    env.pop("RADAR_PYG_RUN_DIR", None)  # never inherit a run folder
    env.pop("LOCAL_RANK", None)
    for key, value in updates.items():
        env[key] = os.pathsep.join([value, *filter(None, [env.get(key)])]) if key == "PYTHONPATH" else value
    env.update(task)
    return env


def rank_log(log: str, rank: int) -> str:
    """The log of task ``rank`` of a job: ``log`` for rank 0, ``<stem>.rank<r>.log`` beside it."""
    return log if rank == 0 else str(Path(log).with_suffix(f".rank{rank}.log"))


def prepare_run_dir(job: Job) -> Optional[str]:
    """Before a job runs: the checkpoint it resumes from (``resume``), else None after removing a
    stale folder without one (``new``)."""
    state = job.state()
    if state == "resume":
        return str(job.last_checkpoint)
    if job.run_dir.exists():
        shutil.rmtree(job.run_dir)
    return None


_LIVE: set = set()
_LIVE_LOCK = threading.Lock()
_STOPPING = threading.Event()


def _parent_death_signal():
    """A ``preexec_fn`` (Linux) that asks the kernel to SIGTERM the job when the thread that
    started it dies, i.e. when the runner dies, even by SIGKILL (``prctl(PR_SET_PDEATHSIG)``):
    no job outlives its runner and writes into a folder the next runner resumes. None elsewhere."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    parent = os.getpid()

    def set_signal() -> None:  # in the child, between fork and exec
        prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
        if os.getppid() != parent:  # the runner died before the call
            os.kill(os.getpid(), signal.SIGTERM)

    return set_signal


def run_command(
    cmd: Sequence[str], log: str, env: dict[str, str], cwd: str, all_tasks: bool = True, task: bool = True
) -> dict:
    """Run ``cmd`` with stdout and stderr into ``log`` (appended); returns ``returncode``,
    ``seconds`` (wall), ``cpu_seconds`` (the child's user + sys), the log's last line and the
    task's ``rank``. ``env``: :func:`job_environment`'s changes to this process's environment
    (:func:`child_environment`). Module-level and picklable: submitit runs it on the node, in
    every task of the job; task ``r`` > 0 (:func:`task_rank`) logs to :func:`rank_log` and, when
    not ``all_tasks`` (a command that is not a DDP fit), returns at once with status 0; not
    ``task`` (the local launcher): this process is no task of a job, its rank is 0. The
    process is registered until it ends, so :func:`stop_all` can stop it, and gets SIGTERM if
    the runner dies (:func:`_parent_death_signal`)."""
    rank, task_env = task_rank() if task else (0, {})
    if rank and not all_tasks:
        return {"returncode": 0, "seconds": 0.0, "cpu_seconds": 0.0, "last_line": "not run on this task", "rank": rank}
    log = rank_log(log, rank)
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    with open(log, "a") as fh:
        fh.write("$ " + " ".join(cmd) + "\n")
        fh.flush()
        with _LIVE_LOCK:
            if _STOPPING.is_set():  # the runner is stopping: do not start
                return {"returncode": None, "seconds": None, "cpu_seconds": None, "last_line": "not started"}
            process = subprocess.Popen(
                list(cmd),
                stdout=fh,
                stderr=subprocess.STDOUT,
                env=child_environment(env, task_env),
                cwd=cwd,
                preexec_fn=_parent_death_signal(),
            )
            _LIVE.add(process)
        try:
            _, status, usage = os.wait4(process.pid, 0)
            process.returncode = os.waitstatus_to_exitcode(status)
        finally:
            with _LIVE_LOCK:
                _LIVE.discard(process)
    lines = [ln for ln in Path(log).read_text(errors="replace").splitlines() if ln.strip()]
    return {
        "returncode": process.returncode,
        "seconds": time.monotonic() - start,
        "cpu_seconds": usage.ru_utime + usage.ru_stime,
        "last_line": lines[-1] if lines else "",
        "rank": rank,
    }


def stop_all(grace_s: float = 30.0) -> int:
    """Stop the job processes of this process: SIGTERM (Lightning stops the fit), SIGKILL after
    ``grace_s``; the job resumes from its ``last.ckpt`` (its last finished epoch) next time.
    Returns how many.
    The threads of :func:`run_command` reap them (``os.wait4``), so only signals are sent here."""
    with _LIVE_LOCK:
        _STOPPING.set()  # no job starts from now on
        live = [p for p in _LIVE if p.returncode is None]
    for process in live:
        os.kill(process.pid, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    while any(p.returncode is None for p in live) and time.monotonic() < deadline:
        time.sleep(0.2)
    for process in live:
        if process.returncode is None:
            os.kill(process.pid, signal.SIGKILL)
    return len(live)


def allow_starts() -> None:
    """Undo :func:`stop_all`'s stop for a later benchmark run in this process."""
    _STOPPING.clear()
