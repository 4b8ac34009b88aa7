"""The benchmark's one progress display (:func:`radar_pyg.benchmark.runner.run_benchmark`).

After every job: the methods x folds grid (``-`` pending, ``queued``, ``run``, ``done``,
``FAIL``; ``done/n`` for a cell of several seeds, ``!`` when one failed), the jobs done, the
time so far (carried over from ``manifest["elapsed_s"]`` of earlier sittings) and an estimate
of the time left: mean wall time of the jobs run in this sitting x jobs left / parallel jobs.
"""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING, Optional

from radar_pyg.benchmark.jobs import OFFICIAL, Job

if TYPE_CHECKING:
    from radar_pyg.benchmark.runner import BenchmarkSpec


class Progress:
    """The one progress display: a methods x folds grid, jobs done, time so far, estimate left."""

    def __init__(self, spec: BenchmarkSpec, jobs: list[Job], manifest: dict, stream=None) -> None:
        self.spec, self.jobs, self.manifest = spec, jobs, manifest
        self.stream = stream or sys.stdout
        self.start = time.monotonic()
        self.before = float(manifest.get("elapsed_s", 0.0))
        self.durations: list[float] = []

    def elapsed(self) -> float:
        return self.before + time.monotonic() - self.start

    def _cell(self, method: str, fold: Optional[int]) -> str:
        states = [
            self.manifest["jobs"][j.key]["status"] for j in self.jobs if j.method.name == method and j.fold == fold
        ]
        if len(states) == 1:
            return {"pending": "-", "queued": "queued", "running": "run", "done": "done", "skipped": "done"}.get(
                states[0], "FAIL"
            )
        done = sum(s in ("done", "skipped") for s in states)
        return f"{done}/{len(states)}" + ("!" if "failed" in states else "")

    def show(self) -> None:
        from radar_pyg.run.console import format_elapsed

        jobs = self.manifest["jobs"]
        status = [jobs[j.key]["status"] for j in self.jobs]
        done = sum(s in ("done", "skipped") for s in status)
        left = sum(s in ("pending", "queued", "running") for s in status)
        estimate = "?"
        if self.durations:
            parallel = min(max(1, self.spec.jobs), max(1, left))
            estimate = "~" + format_elapsed(sum(self.durations) / len(self.durations) * left / parallel)
        elif left == 0:
            estimate = format_elapsed(0)
        folds = [None] if self.spec.folds is None else list(range(self.spec.folds))
        width = max(len(m.name) for m in self.spec.methods)
        head = " ".join(f"{OFFICIAL if f is None else f'fold{f}':>8}" for f in folds)
        lines = [
            f"benchmark: {done}/{len(status)} jobs done ({status.count('skipped')} found done, "
            f"{status.count('failed')} failed, {status.count('running')} running) | elapsed "
            f"{format_elapsed(self.elapsed())} | left {estimate}",
            f"  {'':{width}} {head}",
        ]
        for m in self.spec.methods:
            lines.append(f"  {m.name:{width}} " + " ".join(f"{self._cell(m.name, f):>8}" for f in folds))
        print("\n".join(lines), file=self.stream, flush=True)
