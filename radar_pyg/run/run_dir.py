"""The run folder of a radar_pyg run: where it is, which checkpoint it names (pure, no Lightning).

A run folder is ``<root>/<experiment>/<version>/`` with ``checkpoints/`` inside.
:func:`plan_run` decides it from the options of one command:

* ``version`` given: that folder (new or existing);
* ``fit --ckpt_path last``: the newest run of the experiment with ``checkpoints/last.ckpt``
  (resume), else a new one (with a note saying so);
* ``fit --ckpt_path <run>/checkpoints/X.ckpt``: that checkpoint's run (resume in place);
* otherwise a new timestamped folder (``<stamp>`` for fit, ``<stamp>-<subcommand>`` else).

:func:`claim_run_dir` then creates the folder; a new one atomically, so that two runs started
in the same second never share one (the second takes ``<stamp>-2``).

``--ckpt_path last`` / ``best`` become a file: on fit the run's own ``last.ckpt``; on
validate / test / predict the newest ``last.ckpt`` / ``best*.ckpt`` of the experiment.
A name that finds nothing, or a path that is no file, is a :class:`RunFolderError`
whose one-line message names the option and the fix. Nothing here but :func:`claim_run_dir`
creates a folder.
"""

from __future__ import annotations

import glob
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

RUN_DIR_ENV = "RADAR_PYG_RUN_DIR"
"""Set by the launching process so DDP worker processes use the same run folder."""

NAMED_CHECKPOINTS = {"last": "last.ckpt", "best": "best*.ckpt"}


class RunFolderError(ValueError):
    """A run-folder option that names nothing usable (one-line message with the fix)."""


@dataclass(frozen=True)
class RunPlan:
    """Where a run writes and what it loads.

    Attributes:
        run_dir: the run folder.
        experiment: the experiment name (the run folder's parent).
        ckpt_path: the checkpoint file to load (``None``: start from scratch).
        note: a message for the user (e.g. "nothing to resume"), or ``None``.
        stamp: for a new timestamped folder, its name before any ``-2``, ``-3`` ... (what
            :func:`claim_run_dir` counts on from); ``None``: a given or existing folder.
    """

    run_dir: str
    experiment: str
    ckpt_path: Optional[str] = None
    note: Optional[str] = None
    stamp: Optional[str] = None


def experiment_name(
    name: Optional[str], config_files: Sequence[str] = (), model_class_path: Optional[str] = None
) -> str:
    """``name`` if given, else the stem of the last ``--config`` file, else the model's class name."""
    if name:
        return name
    if config_files:
        return Path(str(config_files[-1])).stem
    return model_class_path.rsplit(".", 1)[-1].lower() if model_class_path else "radar_pyg"


def latest_run(root: str, name: str, checkpoint: str = "last.ckpt") -> Optional[str]:
    """The run folder of ``root/name`` whose ``checkpoints/<checkpoint>`` (glob) is newest, or None."""
    found = glob.glob(os.path.join(root, name, "*", "checkpoints", checkpoint))
    if not found:
        return None
    return str(Path(max(found, key=os.path.getmtime)).parent.parent)


def run_of_checkpoint(path: str) -> Optional[str]:
    """The run folder of a checkpoint at ``<run>/checkpoints/<file>.ckpt``, else None."""
    parent = Path(path).resolve().parent
    return str(parent.parent) if parent.name == "checkpoints" else None


def _versions(stamp: str):
    """``stamp``, ``stamp-2``, ``stamp-3`` ..."""
    yield stamp
    n = 2
    while True:
        yield f"{stamp}-{n}"
        n += 1


def new_version(root: str, name: str, suffix: str = "", stamp: Optional[str] = None) -> str:
    """A version name not yet under ``root/name``: ``<stamp><suffix>``, then ``-2``, ``-3`` ..."""
    stamp = (stamp or time.strftime("%Y%m%d-%H%M%S")) + suffix
    return next(v for v in _versions(stamp) if not os.path.exists(os.path.join(root, name, v)))


def claim_run_dir(plan: RunPlan) -> str:
    """Create the run folder of ``plan`` and return it.

    A given or existing folder (``plan.stamp`` None) is made if missing. A new one is made with
    ``os.mkdir``, which fails if the folder exists, so it belongs to this process alone: when
    another run made it since the plan (two runs started in the same second), the next free
    name of ``plan.stamp``, ``-2``, ``-3`` ..., is taken instead."""
    if plan.stamp is None:
        os.makedirs(plan.run_dir, exist_ok=True)
        return plan.run_dir
    parent = os.path.dirname(plan.run_dir)
    os.makedirs(parent, exist_ok=True)
    for version in _versions(plan.stamp):
        path = os.path.join(parent, version)
        try:
            os.mkdir(path)
        except FileExistsError:
            continue
        return path
    raise AssertionError("unreachable")  # _versions never ends


def release_run_dir(run_dir: str) -> None:
    """Remove ``run_dir`` if it is still empty (a command that failed before writing), and its
    experiment folder if that is empty then; a folder with anything in it is left as it is."""
    for path in (run_dir, os.path.dirname(run_dir)):
        try:
            os.rmdir(path)
        except OSError:  # not empty (or gone): keep it, and its parent
            return


def newest_checkpoint(run_dir: str, pattern: str) -> Optional[str]:
    """The newest ``run_dir/checkpoints/<pattern>`` file, or None."""
    found = glob.glob(os.path.join(run_dir, "checkpoints", pattern))
    return max(found, key=os.path.getmtime) if found else None


def plan_run(
    subcommand: str,
    root: str,
    experiment: str,
    version: Optional[str] = None,
    ckpt_path: Optional[str] = None,
    inherited_run_dir: Optional[str] = None,
) -> RunPlan:
    """The :class:`RunPlan` of one command (see the module docstring).

    ``inherited_run_dir`` is the launching process's folder (a DDP worker process uses it).
    Raises :class:`RunFolderError` for a ``ckpt_path`` that names no file.
    """
    note = None
    run_dir = inherited_run_dir
    if run_dir is None and version:
        run_dir = os.path.join(root, experiment, version)
    elif run_dir is None and subcommand == "fit" and ckpt_path == "last":
        run_dir = latest_run(root, experiment)
        if run_dir is None:
            note = (
                f"--ckpt_path last: no run of '{experiment}' under {root} has checkpoints/last.ckpt; starting a new run"
            )
    elif run_dir is None and subcommand == "fit" and ckpt_path:
        run_dir = run_of_checkpoint(ckpt_path)
    stamp = None
    if run_dir is None:
        suffix = "" if subcommand == "fit" else f"-{subcommand}"
        stamp = time.strftime("%Y%m%d-%H%M%S") + suffix
        run_dir = os.path.join(root, experiment, new_version(root, experiment, stamp=stamp))
    checkpoint = ckpt_path
    if ckpt_path in NAMED_CHECKPOINTS:
        pattern = NAMED_CHECKPOINTS[ckpt_path]
        source = run_dir if subcommand == "fit" else (latest_run(root, experiment, pattern) or run_dir)
        checkpoint = newest_checkpoint(source, pattern)
        if checkpoint is None and not (subcommand == "fit" and ckpt_path == "last"):
            raise RunFolderError(
                f"--ckpt_path {ckpt_path}: no checkpoints/{pattern} in any run of '{experiment}' under "
                f"{root}; train first (python -m radar_pyg.fit) or pass a .ckpt path"
            )
    elif ckpt_path and not os.path.isfile(ckpt_path):
        raise RunFolderError(
            f"--ckpt_path {ckpt_path}: no such checkpoint file; "
            "pass a .ckpt path, or 'last' / 'best' for the newest run of the experiment"
        )
    return RunPlan(run_dir=run_dir, experiment=experiment, ckpt_path=checkpoint, note=note, stamp=stamp)
