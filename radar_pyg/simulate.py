"""Command line of the radar scene simulator.

    python -m radar_pyg.simulate radarscenes --out DIR --sequences N --duration SECONDS --seed K
    python -m radar_pyg.simulate nuscenes --out DIR --scenes N --seed K [--version v1.0-mini]

writes a complete RadarScenes-format dataset, or a nuScenes dataroot of the five radars
(:mod:`radar_pyg.sim.nuscenes`), under DIR (see docs/simulator.md); the same seed gives
the same bytes, whatever ``--workers``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (one sub-command per output format)."""
    ap = argparse.ArgumentParser(prog="python -m radar_pyg.simulate", description="Simulate automotive radar scenes.")
    sub = ap.add_subparsers(dest="format", required=True, metavar="FORMAT")
    rs = sub.add_parser("radarscenes", help="write a RadarScenes-format dataset")
    rs.add_argument("--out", type=Path, required=True, help="dataset root to create (holds data/)")
    rs.add_argument("--sequences", type=int, default=4, help="number of sequences (default 4)")
    rs.add_argument("--duration", type=float, default=30.0, help="seconds per sequence (default 30)")
    rs.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    rs.add_argument(
        "--validation-fraction",
        type=float,
        default=0.25,
        help="share of sequences in category 'validation' (default 0.25)",
    )
    rs.add_argument("--workers", type=int, default=1, help="parallel processes (default 1; same bytes)")
    rs.add_argument("--no-progress", action="store_true", help="no progress bar")
    rs.add_argument("--overwrite", action="store_true", help="write into a folder whose data/ is not empty")
    ns = sub.add_parser("nuscenes", help="write a nuScenes dataroot (five radars, key frames, boxes)")
    ns.add_argument("--out", type=Path, required=True, help="dataroot to create (holds <version>/, samples/, sweeps/)")
    ns.add_argument("--scenes", type=int, default=4, help="number of scenes (default 4; v1.0-mini has at most 10)")
    ns.add_argument("--duration", type=float, default=20.0, help="seconds per scene (default 20, as nuScenes)")
    ns.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ns.add_argument("--version", default="v1.0-mini", help="version folder (default v1.0-mini; else train/val names)")
    ns.add_argument(
        "--validation-fraction", type=float, default=0.25, help="share of scenes named from the val list (default 0.25)"
    )
    ns.add_argument("--workers", type=int, default=1, help="parallel processes (default 1; same bytes)")
    ns.add_argument("--no-progress", action="store_true", help="no progress bar")
    ns.add_argument("--overwrite", action="store_true", help="write into a dataroot whose version folder is not empty")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (2 with a one-line message on bad input)."""
    args = build_parser().parse_args(argv)
    if args.format == "nuscenes":
        return _nuscenes(args)
    from radar_pyg.sim import simulate_radarscenes

    t0 = time.time()
    try:
        root = simulate_radarscenes(
            args.out,
            args.sequences,
            args.duration,
            args.seed,
            validation_fraction=args.validation_fraction,
            workers=args.workers,
            progress=not args.no_progress,
            overwrite=args.overwrite,
        )
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.sequences} sequences x {args.duration:g} s to {root} in {time.time() - t0:.1f} s")
    return 0


def _nuscenes(args) -> int:
    from radar_pyg.sim.dataset import simulate_nuscenes

    t0 = time.time()
    try:
        root = simulate_nuscenes(
            args.out,
            args.scenes,
            args.seed,
            duration=args.duration,
            version=args.version,
            validation_fraction=args.validation_fraction,
            workers=args.workers,
            progress=not args.no_progress,
            overwrite=args.overwrite,
        )
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.scenes} scenes x {args.duration:g} s to {root / args.version} in {time.time() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
