"""``<out>/manifest.json``: what a benchmark ran, on what, and where each job stands.

Keys: ``settings`` (``methods`` name -> config and entry point, ``folds`` (k or
``"official"``), ``seeds``, ``split_seed``, ``data``, ``overrides``: what makes two runs
the same benchmark; a resumed run must match them, :func:`check_same_settings`),
``machine`` (:func:`machine`), ``code`` (:func:`code_version`), ``command``, ``started``,
``updated``, ``elapsed_s`` (wall time of the runner so far, over every sitting) and
``jobs``: ``<method>/<version>`` -> ``status`` (``pending``, ``running``, ``done``,
``skipped``: found done, ``failed``), ``started`` / ``ended`` (UTC, ISO 8601), ``seconds``
(wall) and ``cpu_seconds`` (the job process's user + sys), ``resumed_from`` (the
checkpoint a resumed job started from), ``returncode``, ``log``, ``run_dir``, ``seed``,
``fold``. Written atomically after every change, so an interrupted run leaves a readable file.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any, Iterator

from radar_pyg._atomic import atomic_write_bytes
from radar_pyg.benchmark.methods import REPO, BenchmarkError


def utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def machine() -> dict[str, Any]:
    """Host name, OS, CPU model and count, Python and torch versions, and the GPU, if any."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {
        "host": platform.node(),
        "os": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
    }
    try:
        import torch

        info["torch"] = torch.__version__
        info["gpu"] = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    except ImportError:
        pass
    return info


def code_version() -> dict[str, Any]:
    """``commit`` (git HEAD of the radar_pyg checkout, or ``"unknown"``) and ``dirty`` (uncommitted changes)."""

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True, timeout=30).stdout

    try:
        commit = git("rev-parse", "HEAD").strip() or "unknown"
        dirty = bool(git("status", "--porcelain", "--untracked-files=no").strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "unknown", False
    from radar_pyg import __version__

    return {"commit": commit, "dirty": dirty, "version": __version__}


def manifest_path(out: str | os.PathLike) -> Path:
    return Path(out) / "manifest.json"


def read_manifest(out: str | os.PathLike) -> dict[str, Any] | None:
    """The manifest of ``out``, or None; an unreadable one is a :class:`BenchmarkError`."""
    path = manifest_path(out)
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except ValueError as err:
        raise BenchmarkError(f"{path}: not a benchmark manifest ({err}); remove it or use another --out") from None


def write_manifest(out: str | os.PathLike, manifest: dict[str, Any]) -> None:
    manifest["updated"] = utc_now()
    atomic_write_bytes(manifest_path(out), (json.dumps(manifest, indent=2) + "\n").encode())


def check_same_settings(out: str | os.PathLike, old: dict[str, Any], new: dict[str, Any]) -> None:
    """A resumed benchmark must have the earlier run's folds, seeds, data, overrides and DDP
    ranks per job (more methods may be added, a method's config must be the same file)."""
    a, b = old.get("settings", {}), new["settings"]
    for key in ("folds", "seeds", "split_seed", "data", "overrides", "ranks"):
        if a.get(key) != b.get(key):
            raise BenchmarkError(
                f"{manifest_path(out)}: this folder holds a benchmark with {key}={a.get(key)!r}, not "
                f"{b.get(key)!r}; give the same options to resume it, or another --out"
            )
    for name, method in b["methods"].items():
        if name in a.get("methods", {}) and a["methods"][name] != method:
            raise BenchmarkError(
                f"{manifest_path(out)}: method '{name}' was {a['methods'][name]['config']}, now {method['config']}; "
                "give another --out or another method name"
            )


LOCK = "runner.lock"
"""``<out>/runner.lock``: held (``flock``, exclusive) by the runner that uses the folder; holds its pid."""


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold ``<out>/runner.lock`` while the block runs; a folder another runner holds is a
    :class:`BenchmarkError` naming its pid. The kernel drops the lock when the holder ends
    (killed too), so a stale file never blocks. Where ``fcntl`` is missing (Windows), no lock."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    path = Path(out) / LOCK
    with open(path, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            raise BenchmarkError(
                f"{out}: another benchmark runner (pid {holder}) is using this folder; "
                "wait for it to end (it resumes from where it stands) or give another --out"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
