"""The benchmark run: every method x fold x seed as a job, resumable, with one progress display.

:func:`run_benchmark` (behind ``python -m radar_pyg.benchmark``, :mod:`radar_pyg.benchmark.cli`):

1. checks the inputs before anything runs (each method's config, data and overrides are
   parsed and instantiated by :class:`radar_pyg.run.RadarCLI` without a run; ``folds`` must
   not exceed the data's sequences): a bad one is a one-line :class:`BenchmarkError`; with
   the local launcher it then processes each method's data once (``prepare_data``);
2. locks ``<out>`` (a second runner on the same folder is refused while the first runs) and
   writes ``<out>/manifest.json`` (:mod:`radar_pyg.benchmark.manifest`; a folder that holds
   another benchmark's settings is refused);
3. runs the jobs (:mod:`radar_pyg.benchmark.jobs`) on a launcher
   (:mod:`radar_pyg.benchmark.launchers`): a done job (``results.json``) is skipped, an
   interrupted one resumes from its ``last.ckpt``; each job gets ``threads`` = cores / jobs;
4. prints, after every job, the methods x folds grid, the time so far and an estimate of
   the time left (mean wall time of the jobs run in this sitting x jobs left / parallel jobs);
5. writes the tables and plots (:func:`radar_pyg.benchmark.tables.write_tables`).

A failed job is recorded (status ``failed``, its log) and the others go on; the run then
ends with a one-line error naming the logs.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

from radar_pyg.benchmark import manifest as mf
from radar_pyg.benchmark.jobs import (
    OFFICIAL,
    Job,
    allow_starts,
    job_environment,
    prepare_run_dir,
    run_command,
    stop_all,
)
from radar_pyg.benchmark.launchers import (
    LocalLauncher,
    check_distribution,
    distributed_overrides,
    submitit_launcher,
    task_results,
)
from radar_pyg.benchmark.methods import FIT, REPO, BenchmarkError, DataChoice, Method
from radar_pyg.benchmark.progress import Progress

RESERVED = (
    "--run.root",
    "--run.name",
    "--run.version",
    "--run.threads",
    "--seed_everything",
    "--ckpt_path",
    "--config",
)
RESERVED_DATA = ("test_fold", "num_folds", "fold", "seed")


@dataclass
class BenchmarkSpec:
    """What to run (the options of ``python -m radar_pyg.benchmark``)."""

    methods: list[Method]
    data: DataChoice
    folds: Optional[int]  # None: the official split
    out: str
    seeds: list[int] = field(default_factory=lambda: [0])
    split_seed: int = 0
    jobs: int = 1
    overrides: list[str] = field(default_factory=list)
    launcher: str = "local"
    cpus: int = field(default_factory=lambda: os.cpu_count() or 1)
    timeout_min: int = 24 * 60
    gpus_per_job: int = 0
    nodes_per_job: int = 1
    tasks_per_node: Optional[int] = None  # None: one per GPU (gpus_per_job), else 1
    partition: Optional[str] = None
    submitit_cluster: Optional[str] = None
    check_inputs: bool = True
    tables: bool = True
    dry_run: bool = False

    @property
    def threads(self) -> int:
        return max(1, self.cpus // max(1, self.jobs))

    @property
    def tasks(self) -> int:
        """Tasks (DDP ranks) per node of a job."""
        return self.tasks_per_node if self.tasks_per_node is not None else max(1, self.gpus_per_job)

    def job_overrides(self, method: Method) -> list[str]:
        """The user's overrides, then (a fit over several tasks) the DDP trainer options."""
        if method.entry is not FIT:
            return list(self.overrides)
        extra = distributed_overrides(self.nodes_per_job, self.tasks, self.gpus_per_job, self.overrides)
        return [*self.overrides, *extra]

    def settings(self) -> dict:
        settings = {
            "methods": {m.name: {"config": m.config, "entry": m.entry.module} for m in self.methods},
            "folds": OFFICIAL if self.folds is None else self.folds,
            "seeds": list(self.seeds),
            "split_seed": self.split_seed,
            "data": {"name": self.data.name, "piece": self.data.piece, "root": self.data.root},
            "overrides": list(self.overrides),
        }
        if self.nodes_per_job * self.tasks > 1:  # DDP over several ranks trains another batch a step
            settings["ranks"] = {"nodes": self.nodes_per_job, "tasks_per_node": self.tasks}
        return settings

    def job_list(self) -> list[Job]:
        """Fold by fold (so the paired comparison fills early), each method, each seed."""
        folds = [None] if self.folds is None else list(range(self.folds))
        return [Job(m, f, self.folds, s, self.out) for f in folds for m in self.methods for s in self.seeds]


def check_overrides(overrides: Sequence[str], methods: Sequence[Method]) -> None:
    """The runner owns the run folder, the seeds and the fold: overriding them is an error."""
    keys = {m.data_key for m in methods}
    for arg in overrides:
        opt = arg.split("=", 1)[0]
        if not opt.startswith("--"):
            continue
        owned = opt in RESERVED or any(opt == f"--{k}.init_args.{r}" for k in keys for r in RESERVED_DATA)
        if owned:
            raise BenchmarkError(
                f"{opt}: set by the benchmark runner for every job "
                "(use --seeds, --folds, --split_seed, --out, --jobs / --cpus)"
            )


def count_sequences(datamodule) -> tuple[int, str]:
    """How many sequences (scenes) the data module's data has, and where that was read."""
    from radar_pyg.data.builtin import BUILTIN
    from radar_pyg.data.sources import labelled_scenes

    source = datamodule.source
    if source.root is None:
        return len(BUILTIN[source.builtin].categories), f"the built-in {source.builtin}"
    if source.format == "nuscenes":
        return len(labelled_scenes(source.root, source.version)), str(source.root / source.version)
    path = source.root / "data" / "sequences.json"
    path = path if path.is_file() else source.root / "sequences.json"
    return len(json.loads(path.read_text())["sequences"]), str(path)


def check_inputs(spec: BenchmarkSpec, prepare: bool = False) -> None:
    """Parse and instantiate each radar_pyg.fit method as its job would (no run), and check the folds.

    A config or override RadarCLI refuses ends the run with RadarCLI's own one-line error (exit 2).
    ``prepare``: also run each data module's ``prepare_data`` (the processed-window cache) here,
    once, before the jobs start, so that jobs running side by side do not each process the
    same data (each would, the atomic cache keeping one result)."""
    from radar_pyg.benchmark.quiet import quiet_lightning
    from radar_pyg.run import RadarCLI

    with quiet_lightning():
        for method in spec.methods:
            if method.entry.module == "radar_pyg.fit":  # other entry points check their options in their job
                datamodule = _check_method(spec, method, RadarCLI)
                if prepare and hasattr(datamodule, "prepare_data"):
                    datamodule.prepare_data()


def _check_method(spec: BenchmarkSpec, method: Method, cli_class):
    args = ["--config", method.config, *method.entry.data_args(method.data_key, spec.data.piece, spec.data.root)]
    cli = cli_class(
        args=[*args, *method.entry.defaults, *spec.overrides, "--run.threads", str(spec.threads)], run=False
    )
    datamodule = cli.datamodule
    if spec.folds is not None and hasattr(datamodule, "source"):
        n, where = count_sequences(datamodule)
        if not 2 <= spec.folds <= n:
            raise BenchmarkError(
                f"--folds {spec.folds}: {where} has {n} sequences; cross-validation by sequence needs "
                f"2..{n} folds (or --folds official)"
            )
    return datamodule


def run_benchmark(spec: BenchmarkSpec) -> dict:
    """Run the benchmark of ``spec`` (module docstring); returns the final manifest."""
    check_overrides(spec.overrides, spec.methods)
    if spec.jobs < 1:
        raise BenchmarkError(f"--jobs {spec.jobs}: must be >= 1")
    check_distribution(spec.launcher, spec.nodes_per_job, spec.tasks, spec.overrides)
    if spec.check_inputs:  # local jobs: the data processed here, once (submitit: in the jobs, on their nodes)
        check_inputs(spec, prepare=not spec.dry_run and spec.launcher == "local")
    if spec.dry_run:
        for job in spec.job_list():
            state = job.state()
            cmd = job.command(
                spec.data, spec.job_overrides(job.method), spec.threads, spec.split_seed, state == "resume"
            )
            print(f"{job.key}: {state}\n  " + " ".join(cmd[1:] if state != "done" else ["(skipped)"]), flush=True)
        return {"settings": spec.settings(), "jobs": {}}
    out = Path(spec.out)
    out.mkdir(parents=True, exist_ok=True)
    with mf.folder_lock(out):  # one runner per folder: two would run the same jobs and race on the manifest
        return _run_in(out, spec)


def _run_in(out: Path, spec: BenchmarkSpec) -> dict:
    old = mf.read_manifest(out)
    new = {"settings": spec.settings()}
    if old is not None:
        mf.check_same_settings(out, old, new)
        new["settings"]["methods"] = {**old["settings"]["methods"], **new["settings"]["methods"]}
    manifest = {
        **new,
        "machine": mf.machine(),
        "code": mf.code_version(),
        "command": list(sys.argv),
        "launcher": spec.launcher,
        "jobs_in_parallel": spec.jobs,
        "threads_per_job": spec.threads,
        "started": (old or {}).get("started", mf.utc_now()),
        "elapsed_s": float((old or {}).get("elapsed_s", 0.0)),
        "jobs": dict((old or {}).get("jobs", {})),
    }
    jobs = spec.job_list()
    for job in jobs:
        entry = manifest["jobs"].setdefault(job.key, {})
        entry.update(method=job.method.name, fold=job.fold, seed=job.seed, run_dir=str(job.run_dir), log=str(job.log))
        entry["status"] = "skipped" if job.state() == "done" else "pending"
    mf.write_manifest(out, manifest)
    progress = Progress(spec, jobs, manifest)
    progress.show()
    launcher = _launcher(spec)
    env = job_environment(spec.threads, local=spec.launcher == "local")
    running: dict = {}
    previous = _sigterm_is_interrupt()
    try:
        for job in jobs:
            if manifest["jobs"][job.key]["status"] == "skipped":
                continue
            resume = prepare_run_dir(job)
            cmd = job.command(
                spec.data, spec.job_overrides(job.method), spec.threads, spec.split_seed, resume is not None
            )
            entry = manifest["jobs"][job.key]
            entry.update(status="queued", started=None, resumed_from=resume, command=cmd)
            all_tasks = job.method.entry is FIT  # a DDP fit on every task; anything else on task 0
            submitted = (cmd, str(job.log), env, str(REPO), all_tasks, spec.launcher != "local")
            running[job.key] = launcher.submit(run_command, *submitted)
        mf.write_manifest(out, manifest)
        progress.show()
        while running:
            started = [k for k, h in running.items() if manifest["jobs"][k]["status"] == "queued" and _started(h)]
            for key in started:
                manifest["jobs"][key].update(status="running", started=mf.utc_now())
            finished = [k for k, handle in running.items() if handle.done()]
            if started and not finished:
                mf.write_manifest(out, manifest)
                progress.show()
            if not finished:
                time.sleep(0.2)
                continue
            for key in finished:
                _record(manifest["jobs"][key], running.pop(key), progress)
            manifest["elapsed_s"] = progress.elapsed()
            mf.write_manifest(out, manifest)
            progress.show()
    except BaseException:  # Ctrl+C, SIGTERM: stop the local jobs; they resume from last.ckpt next time
        if spec.launcher == "local":
            launcher.cancel_queued()
            print(f"benchmark interrupted: stopped {stop_all()} running job(s)", file=sys.stderr, flush=True)
        raise
    finally:
        manifest["elapsed_s"] = progress.elapsed()
        for key in running:  # interrupted: these restart (or resume) next time
            manifest["jobs"][key]["status"] = "pending"
        mf.write_manifest(out, manifest)
        launcher.shutdown()
        allow_starts()
        if previous is not None:
            import signal

            signal.signal(signal.SIGTERM, previous)
    if spec.tables:
        from radar_pyg.benchmark.tables import write_tables

        for path in write_tables(out):
            print(f"wrote {path}", flush=True)
    failed = [k for k, e in manifest["jobs"].items() if e["status"] == "failed"]
    if failed:
        logs = ", ".join(manifest["jobs"][k]["log"] for k in failed[:3])
        raise BenchmarkError(f"{len(failed)} job(s) failed ({', '.join(failed[:3])}); see {logs}")
    return manifest


def _sigterm_is_interrupt():
    """SIGTERM (a scheduler's or a shutdown's stop) interrupts the runner as Ctrl+C does; returns
    the handler it replaced (None off the main thread, where none is installed)."""
    import signal
    import threading

    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, interrupt)


def _started(handle) -> bool:
    """Whether a job has left the launcher's queue (a Future's ``running()``; a submitit job's state)."""
    if hasattr(handle, "running"):
        return handle.running() or handle.done()
    return getattr(handle, "state", "PENDING") not in ("PENDING", "UNKNOWN", "REQUEUED")


def _record(entry: dict, handle, progress: Progress) -> None:
    try:
        results = task_results(handle)
        result = results[0]
        if result["returncode"] is None:  # stopped before it started
            entry["status"] = "pending"
            return
        failed = [r for r in results[1:] if r["returncode"] != 0]
        if failed:  # a rank of a DDP job failed: the job failed (task 0's times kept)
            result = {
                **result,
                "returncode": failed[0]["returncode"],
                "last_line": f"task {failed[0].get('rank')}: {failed[0]['last_line']}",
            }
    except Exception as err:  # the launcher lost the job (submitit: killed, timed out)
        result = {"returncode": -1, "seconds": None, "cpu_seconds": None, "last_line": f"{type(err).__name__}: {err}"}
    done = result["returncode"] == 0 and Path(entry["run_dir"], "results.json").is_file()
    entry.update(status="done" if done else "failed", ended=mf.utc_now(), **result)
    entry["started"] = entry.get("started") or entry["ended"]
    if result.get("seconds") is not None:
        progress.durations.append(float(result["seconds"]))


def _launcher(spec: BenchmarkSpec):
    if spec.launcher == "local":
        return LocalLauncher(spec.jobs)
    if spec.launcher == "submitit":
        return submitit_launcher(
            Path(spec.out) / "submitit",
            cpus_per_task=spec.threads,
            timeout_min=spec.timeout_min,
            gpus_per_node=spec.gpus_per_job,
            partition=spec.partition,
            cluster=spec.submitit_cluster,
            nodes=spec.nodes_per_job,
            tasks_per_node=spec.tasks,
        )
    raise BenchmarkError(f"--launcher {spec.launcher}: choose local or submitit")
