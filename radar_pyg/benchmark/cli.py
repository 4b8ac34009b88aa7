"""The options of ``python -m radar_pyg.benchmark`` (argparse) and :func:`main`.

    python -m radar_pyg.benchmark --methods radar_dgcnn,dgcnn --data radarscenes --folds 5 --out DIR \\
        [--seeds 0,1,2] [--jobs 2] [--launcher local|submitit] [--trainer.max_epochs 3 ...]
    python -m radar_pyg.benchmark --config benchmark.yaml [more options, which win]

A ``--config`` YAML lists the same options as keys (``methods: [radar_dgcnn, dgcnn]``,
``folds: 5``, ``seeds: [0, 1]``, ``out: DIR``, ...; a list is joined by commas) and the
overrides handed to the jobs as ``overrides: [--trainer.max_epochs, "3"]``.

Every option the runner does not know is handed to each job's ``python -m radar_pyg.fit``
as it is (``--trainer.max_epochs 3``, ``--trainer experiments/trainer/long_cpu.yaml``,
``--model.optimizer ...``); the run folder, seeds and fold are the runner's. A bad input is
one ``error:`` line (exit status 2); failed jobs end the run with exit status 1; Ctrl+C or
SIGTERM stops the running jobs (exit status 130) and the same command resumes.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Optional, Sequence

import yaml

from radar_pyg.benchmark.jobs import OFFICIAL
from radar_pyg.benchmark.methods import EXPERIMENTS, BenchmarkError, data_override, resolve_methods
from radar_pyg.benchmark.runner import BenchmarkSpec, run_benchmark

_FORWARDED = (
    "--trainer",
    "--model",
    "--data.",
    "--checkpoint",
    "--run.",
    "--optimizer",
    "--lr_scheduler",
    "--clustering.",
    "--classifier.",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit status 2
        raise BenchmarkError(message)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m radar_pyg.benchmark", description=__doc__.split("\n")[0], allow_abbrev=False)
    p.add_argument("--config", help="a YAML file listing these options (and overrides: [...])")
    p.add_argument("--methods", required=True, help="comma-separated: names of experiments/*.yaml or NAME=config.yaml")
    p.add_argument("--data", default="radarscenes", help="radarscenes | nuscenes (built-in) | a dataset root | a .yaml")
    p.add_argument("--folds", default="5", help="k of cross-validation by sequence (thesis 5.7.4.1), or 'official'")
    p.add_argument("--out", required=True, help="benchmark folder: runs/, logs/, manifest.json, tables")
    p.add_argument("--seeds", default="0", help="comma-separated training seeds (seed_everything), e.g. 0,1,2")
    p.add_argument("--split_seed", type=int, default=0, help="seed of the fold cut (data.init_args.seed), all methods")
    p.add_argument("--jobs", type=int, default=1, help="jobs in parallel; each gets cores / jobs threads")
    p.add_argument("--cpus", type=int, default=os.cpu_count() or 1, help="cores to share among the jobs")
    p.add_argument("--launcher", choices=("local", "submitit"), default="local", help="where the jobs run")
    p.add_argument("--timeout_min", type=int, default=24 * 60, help="submitit: time limit of a job (min)")
    p.add_argument("--gpus_per_job", type=int, default=0, help="submitit: GPUs per node of a job (one DDP rank each)")
    p.add_argument("--nodes_per_job", type=int, default=1, help="submitit: nodes of a job (one DDP fit over all)")
    p.add_argument(
        "--tasks_per_node", type=int, default=None, help="submitit: DDP ranks a node (default: one per GPU, else 1)"
    )
    p.add_argument("--partition", default=None, help="submitit: SLURM partition")
    p.add_argument("--experiments", default=str(EXPERIMENTS), help="folder the method names are looked up in")
    p.add_argument("--no_tables", action="store_true", help="run the jobs only")
    p.add_argument("--dry_run", action="store_true", help="check the inputs, print each job's state and command, stop")
    return p


def _ints(text: str, option: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise BenchmarkError(f"{option} {text}: give comma-separated integers, e.g. {option} 0,1,2") from None
    if not values or len(set(values)) != len(values):
        raise BenchmarkError(f"{option} {text}: give each integer once, at least one")
    return values


def config_args(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``--config FILE`` replaced by the options FILE lists (module docstring),
    given first so the command line's own options win."""
    argv = list(argv)
    if "--config" not in argv:
        return argv
    i = argv.index("--config")
    if i + 1 >= len(argv):
        raise BenchmarkError("--config: give a YAML file of benchmark options")
    path = Path(argv[i + 1])
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise BenchmarkError(f"--config {path}: cannot read it ({type(err).__name__}); give a YAML file") from None
    if not isinstance(doc, dict):
        raise BenchmarkError(f"--config {path}: not a mapping of options (methods: ..., folds: ..., out: ...)")
    known = {a.dest for a in build_parser()._actions} - {"help", "config"}
    listed: list[str] = []
    for key, value in doc.items():
        if key == "overrides":
            listed += [str(v) for v in (value or [])]
            continue
        if key not in known:
            raise BenchmarkError(f"--config {path}: unknown key '{key}'; the keys are {', '.join(sorted(known))}")
        if isinstance(value, bool):
            listed += [f"--{key}"] if value else []
        else:
            listed += [f"--{key}", ",".join(map(str, value)) if isinstance(value, list) else str(value)]
    return [*listed, *argv[:i], *argv[i + 2 :]]  # argparse keeps an option's last value: the command line's


def parse_spec(argv: Optional[Sequence[str]] = None) -> BenchmarkSpec:
    """The :class:`BenchmarkSpec` of the command line; a :class:`BenchmarkError` for a bad one."""
    argv = config_args(sys.argv[1:] if argv is None else argv)
    args, rest = build_parser().parse_known_args(argv)
    for arg in rest:
        if arg.startswith("-") and not arg.startswith(_FORWARDED):
            raise BenchmarkError(f"{arg}: unknown option; see python -m radar_pyg.benchmark --help")
    experiments = Path(args.experiments)
    data = data_override(args.data, experiments)
    methods = resolve_methods(args.methods, experiments, data.format)  # a format's variant of a method first
    if args.folds == OFFICIAL:
        folds = None
    else:
        try:
            folds = int(args.folds)
        except ValueError:
            raise BenchmarkError(f"--folds {args.folds}: give k >= 2 or 'official'") from None
        if folds < 2:
            raise BenchmarkError(f"--folds {folds}: cross-validation needs k >= 2 (or --folds official)")
    return BenchmarkSpec(
        methods=methods,
        data=data,
        folds=folds,
        out=args.out,
        seeds=_ints(args.seeds, "--seeds"),
        split_seed=args.split_seed,
        jobs=args.jobs,
        overrides=list(rest),
        launcher=args.launcher,
        cpus=args.cpus,
        timeout_min=args.timeout_min,
        gpus_per_job=args.gpus_per_job,
        nodes_per_job=args.nodes_per_job,
        tasks_per_node=args.tasks_per_node,
        partition=args.partition,
        tables=not args.no_tables,
        dry_run=args.dry_run,
    )


def main(argv: Optional[Sequence[str]] = None) -> dict:
    """Parse, run, write the tables; a :class:`BenchmarkError` is one ``error:`` line (exit 2, 1 for failed jobs)."""
    from radar_pyg.run.console import fail

    try:
        spec = parse_spec(argv)
        return run_benchmark(spec)
    except KeyboardInterrupt:
        print("benchmark interrupted; the same command resumes it", file=sys.stderr, flush=True)
        raise SystemExit(130) from None
    except BenchmarkError as err:
        if "job(s) failed" in str(err):
            print(f"error: {err}", flush=True)
            raise SystemExit(1) from None
        fail(str(err))
