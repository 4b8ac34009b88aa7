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


def job_environment(threads: int) -> dict[str, str]:
    """The environment of a job: this one, ``OMP_NUM_THREADS`` = ``threads`` and this radar_pyg first on the path."""
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = str(threads)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    env.pop("RADAR_PYG_RUN_DIR", None)  # never inherit a run folder
    env.pop("LOCAL_RANK", None)
    return env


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


def run_command(cmd: Sequence[str], log: str, env: dict[str, str], cwd: str) -> dict:
    """Run ``cmd`` with stdout and stderr into ``log`` (appended); returns ``returncode``,
    ``seconds`` (wall), ``cpu_seconds`` (the child's user + sys) and the log's last line.
    Module-level and picklable: submitit runs it on the node. The process is registered
    until it ends, so :func:`stop_all` can stop it, and gets SIGTERM if the runner dies
    (:func:`_parent_death_signal`)."""
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    with open(log, "a") as fh:
        fh.write("$ " + " ".join(cmd) + "\n")
        fh.flush()
        with _LIVE_LOCK:
            if _STOPPING.is_set():  # the runner is stopping: do not start
                return {"returncode": None, "seconds": None, "cpu_seconds": None, "last_line": "not started"}
            process = subprocess.Popen(
                list(cmd), stdout=fh, stderr=subprocess.STDOUT, env=env, cwd=cwd, preexec_fn=_parent_death_signal()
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
