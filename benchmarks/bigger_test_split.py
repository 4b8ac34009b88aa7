"""A larger test split for a built-in dataset: its training sequences plus new simulated test drives.

    python benchmarks/bigger_test_split.py --builtin sim-default --out ROOT --sequences 16 --seed 101

writes the RadarScenes root ROOT whose category "train" sequences are the built-in's own
(symlinks to the cached drives: the same names and bytes, the validation drives among them)
and whose test split (category "validation") is ``--sequences`` drives simulated with seed
``--seed``, named ``sequence_<--offset + i>`` so that no name is shared with a training drive
(default offset: the first multiple of 100 above the built-in's highest sequence number: 100
for sim-default and sim-default-4x, 200 for sim-default-8x).
The built-in's own test sequences are left out. A checkpoint fitted on the built-in data sees
the same train split there (the same feature statistics, class weights and validation drives,
hence the same STATIC threshold) and is scored on the new drives only; so is a difficulty
baseline. The script prints both commands (docs/learning.md, "A four times larger test split").

Drive i of the new ones is drawn from seed ``(--seed, i - 1)`` (``radar_pyg.sim``), so with
another seed than the built-in's it is a new draw of the same scenario distribution.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from radar_pyg._atomic import atomic_dir, remove_tree
from radar_pyg.data.builtin import BUILTIN, builtin_root
from radar_pyg.sim import simulate_radarscenes

PROG = "bigger_test_split"


def default_offset(names) -> int:
    """The first multiple of 100 above every ``sequence_<N>`` of ``names`` (others ignored)."""
    numbers = [int(n[9:]) for n in names if n.startswith("sequence_") and n[9:].isdigit()]
    return 100 * (max(numbers, default=0) // 100 + 1)


def build(source: Path, out: Path, sequences: int, duration: float, seed: int, offset: int | None = None) -> list[str]:
    """Write the root ``out`` (see the module docstring); returns the names of its test drives.

    ``source`` is a RadarScenes root (holding ``data/sequences.json``); ``out`` must not exist
    or be an empty folder; it is written whole or not at all. ``offset``: ``None`` for
    :func:`default_offset` of the source's names."""
    index = json.loads((source / "data" / "sequences.json").read_text())["sequences"]
    train = [name for name, entry in index.items() if entry["category"] == "train"]
    offset = default_offset(index) if offset is None else offset
    new = [f"sequence_{offset + i}" for i in range(1, sequences + 1)]
    if set(new) & set(index):
        raise ValueError(
            f"--offset {offset}: the new names {new[0]} ... {new[-1]} meet {source}'s; give a larger --offset"
        )
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"--out {out} is not empty; give a new folder")
    with atomic_dir(out) as tmp:  # nothing at ``out`` unless complete
        sim = tmp / "simulated"
        simulate_radarscenes(sim, sequences, duration, seed, categories=["validation"] * sequences, progress=False)
        data = tmp / "data"
        data.mkdir()
        sensors = (source / "data" / "sensors.json").read_bytes()
        if (sim / "data" / "sensors.json").read_bytes() != sensors:
            raise ValueError(f"{source}: its sensors.json is not the simulator's mounting; give a simulated root")
        (data / "sensors.json").write_bytes(sensors)
        for name in train:
            os.symlink((source / "data" / name).resolve(), data / name)
        for i, name in enumerate(new, start=1):
            (sim / "data" / f"sequence_{i}").rename(data / name)
            scenes = data / name / "scenes.json"
            meta = json.loads(scenes.read_text())
            meta["sequence_name"] = name
            scenes.write_text(json.dumps(meta, indent=2))
        remove_tree(sim)
        entries = {name: {"category": "train"} for name in train} | {name: {"category": "validation"} for name in new}
        (data / "sequences.json").write_text(json.dumps({"n_sequences": len(entries), "sequences": entries}, indent=2))
    return new


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--builtin", default="sim-default", help="the built-in dataset whose training drives are kept")
    ap.add_argument("--out", required=True, help="the root to write (a new or empty folder)")
    ap.add_argument("--sequences", type=int, default=16, help="new test drives (default 16: 4x sim-default's test)")
    ap.add_argument("--duration", type=float, default=None, help="seconds per drive (default: the built-in's)")
    ap.add_argument("--seed", type=int, default=101, help="seed of the new drives (not the built-in's)")
    ap.add_argument(
        "--offset", type=int, default=None, help="the new drives are sequence_<offset + i> (default: see above)"
    )
    args = ap.parse_args(argv)
    spec = BUILTIN.get(args.builtin)
    if spec is None or spec.format != "radarscenes":
        names = sorted(n for n, s in BUILTIN.items() if s.format == "radarscenes")
        print(
            f"{PROG}: --builtin {args.builtin!r} is not a built-in RadarScenes dataset; one of {names}",
            file=sys.stderr,
        )
        return 2
    if args.sequences < 1:
        print(f"{PROG}: --sequences {args.sequences} must be >= 1", file=sys.stderr)
        return 2
    if args.seed == spec.seed:
        print(
            f"{PROG}: --seed {args.seed} is {args.builtin}'s own seed (the same drives); give another",
            file=sys.stderr,
        )
        return 2
    duration = spec.duration if args.duration is None else args.duration
    try:
        build(builtin_root(args.builtin), Path(args.out), args.sequences, duration, args.seed, args.offset)
    except ValueError as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    val = ",".join(spec.val_names)  # empty for a built-in without validation drives: val_fraction then
    model_val = f" --data.init_args.val_sequences '[{val}]'" if val else ""
    baseline_val = f" --val-sequences {val}" if val else ""
    print(f"wrote {args.out}: {args.builtin}'s training drives + {args.sequences} test drives of seed {args.seed}")
    print(
        f"  python -m radar_pyg.test --config experiments/radar_dgcnn.yaml --ckpt_path RUN/checkpoints/last.ckpt \\\n"
        f"      --data.init_args.root {args.out}{model_val}"
    )
    print(f"  python benchmarks/difficulty.py --root {args.out} --static-threshold{baseline_val}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
