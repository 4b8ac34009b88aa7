"""The built-in simulated datasets: what radar_pyg trains on when no dataset is given.

``BUILTIN`` names the specs: :class:`SimSpec` (RadarScenes format) and
:class:`NuScenesSimSpec` (a nuScenes dataroot, :func:`radar_pyg.sim.dataset.simulate_nuscenes`);
a spec's ``format`` says which. :func:`builtin_root` generates a dataset into a cache folder
on first use (atomically, :func:`radar_pyg._atomic.atomic_dir`: a temporary folder renamed
into place, so an interrupted run never leaves half a dataset) and reuses it afterwards.
The folder name holds a hash of the spec and of :data:`radar_pyg.sim.SIMULATOR_VERSION`, so
a new simulator never reuses old data. :func:`resolve_root` is how every entry point turns
a ``root`` argument into a path: ``None`` means the built-in dataset, a given path must be
a RadarScenes root (a real root is never replaced by simulated data).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

from radar_pyg._atomic import atomic_dir, remove_stale_temps
from radar_pyg.io.errors import DatasetFormatError


@dataclass(frozen=True)
class SimSpec:
    """A simulated dataset: ``sequences`` drives of ``duration`` s from ``seed``, with a
    share ``validation_fraction`` of them in category "validation" (the test split), then
    ``val_sequences`` more drives of category "train" that are the dataset's **model
    validation split** (:attr:`val_names`; what :class:`~radar_pyg.data.RadarDataModule`
    validates on by default, and where ``benchmarks/difficulty.py`` chooses its operating
    point), then ``extra_train_sequences`` more drives of category "train" that are only
    trained on (more objects to learn from; the test and validation drives stay the same).
    Sequence i is drawn from seed ``(seed, i - 1)`` whatever the count, so adding validation
    or training drives leaves the drives before them byte-identical."""

    sequences: int
    duration: float
    seed: int = 0
    validation_fraction: float = 0.25
    val_sequences: int = 0
    extra_train_sequences: int = 0

    @property
    def total(self) -> int:
        """Number of drives written: ``sequences + val_sequences + extra_train_sequences``."""
        return self.sequences + self.val_sequences + self.extra_train_sequences

    @property
    def categories(self) -> list[str]:
        """Official category of each of the :attr:`total` drives, in order."""
        from radar_pyg.sim.dataset import split_categories

        extra = self.val_sequences + self.extra_train_sequences
        return split_categories(self.sequences, self.validation_fraction) + ["train"] * extra

    @property
    def val_names(self) -> list[str]:
        """Names of the validation drives (``sequence_<sequences + 1>`` on); empty when none."""
        return [f"sequence_{self.sequences + 1 + i}" for i in range(self.val_sequences)]

    format = "radarscenes"  # a class attribute, not a field: the spec keys stay as they were


@dataclass(frozen=True)
class NuScenesSimSpec:
    """A simulated nuScenes dataroot (version folder ``version``): ``scenes`` drives of
    ``duration`` s from ``seed`` named from the devkit's official lists, a share
    ``validation_fraction`` of them from the ``val`` list (the test split), then
    ``val_scenes`` more from the ``train`` list that are the model validation split
    (:attr:`val_names`). Scene i is drawn from seed ``(seed, i)`` whatever the count."""

    scenes: int
    duration: float = 20.0
    seed: int = 0
    version: str = "v1.0-mini"
    validation_fraction: float = 0.25
    val_scenes: int = 0

    format = "nuscenes"

    @property
    def categories(self) -> list[str]:
        """Official split of each of the ``scenes + val_scenes`` drives ("train" / "validation")."""
        from radar_pyg.sim.dataset import split_categories

        return split_categories(self.scenes, self.validation_fraction) + ["train"] * self.val_scenes

    @property
    def names(self) -> list[str]:
        """The scene names, in order (:func:`radar_pyg.sim.dataset.official_scene_names`)."""
        from radar_pyg.sim.dataset import official_scene_names

        cats = self.categories
        return official_scene_names(len(cats), self.version, categories=cats)

    @property
    def val_names(self) -> list[str]:
        """Names of the validation scenes (the last ``val_scenes``); empty when none."""
        return self.names[self.scenes :] if self.val_scenes else []


BUILTIN: dict[str, SimSpec | NuScenesSimSpec] = {
    "sim-default": SimSpec(sequences=16, duration=30.0, seed=0, val_sequences=4),
    "sim-default-4x": SimSpec(sequences=16, duration=30.0, seed=0, val_sequences=4, extra_train_sequences=36),
    "sim-default-8x": SimSpec(sequences=16, duration=30.0, seed=0, val_sequences=4, extra_train_sequences=84),
    "sim-small": SimSpec(sequences=4, duration=15.0, seed=0),
    "sim-tiny": SimSpec(sequences=2, duration=4.0, seed=0, validation_fraction=0.5),
    "sim-nuscenes-default": NuScenesSimSpec(scenes=16, duration=20.0, seed=0, version="v1.0-trainval", val_scenes=4),
    "sim-nuscenes-tiny": NuScenesSimSpec(scenes=3, duration=4.0, seed=0, validation_fraction=1 / 3),
}
"""Named built-in datasets. sim-default: 16 x 30 s (about 960 windows of 500 ms: 12 train,
4 test sequences in category "validation") plus 4 x 30 s that validate the model
(sequence_17 ... sequence_20, category "train"; docs/learning.md, "A validation split that
can choose a checkpoint"), sized so DGCNN trains in minutes on a 2-core CPU; sim-default-4x:
the same 20 drives byte for byte plus 36 training drives (sequence_21 ... sequence_56), so 4x
the training drives (48) with the same validation and test detections (an opt-in:
``--data.init_args.builtin sim-default-4x``; docs/learning.md, "Four times the training
drives"); sim-default-8x: sim-default-4x's 56 drives byte for byte plus 48 more training
drives (96 training drives in all; docs/learning.md, "Eight times the training drives");
sim-tiny: tests.
sim-nuscenes-default: the nuScenes dataroot of 16 x 20 s scenes (one window per 2 Hz key
frame, about 640 windows: 12 scenes of the official ``train`` list, 4 of ``val``, the test
split) plus 4 x 20 s ``train`` scenes that validate the model, version folder v1.0-trainval
(v1.0-mini has only 8 + 2 names); sim-nuscenes-tiny: 3 x 4 s in v1.0-mini (2 train, 1 val), tests."""

CACHE_ENV = "RADAR_PYG_CACHE"
"""Environment variable overriding the cache folder (default ``~/.cache/radar_pyg``)."""


def cache_dir(cache_dir: str | os.PathLike | None = None) -> Path:
    """The cache folder: ``cache_dir``, else ``$RADAR_PYG_CACHE``, else ``~/.cache/radar_pyg``."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "radar_pyg"


def spec_key(spec: SimSpec | NuScenesSimSpec) -> str:
    """12 hex digits identifying the spec, the simulator version and its parameter tables
    (any other change of the model must bump ``SIMULATOR_VERSION``); a nuScenes spec also
    hashes the nuScenes sensor tables of :mod:`radar_pyg.sim.nuscenes`."""
    from radar_pyg.sim import SIMULATOR_VERSION, SimConfig
    from radar_pyg.sim.config import ACTOR_CLASSES, MATERIALS

    if isinstance(spec, NuScenesSimSpec):
        from radar_pyg.sim import nuscenes as sim_nuscenes

        tables = {
            name: getattr(sim_nuscenes, name)
            for name in ("NUSCENES_MOUNTINGS", "MAX_POINTS", "ANNOTATION_RANGE", "KEYFRAME_PERIOD_US")
            + ("CATEGORY_OF_LABEL", "BOX_HEIGHT")
        }
        payload = {
            "format": "nuscenes",
            "spec": asdict(spec),
            "simulator": SIMULATOR_VERSION,
            "config": sim_nuscenes.nuscenes_config().as_dict(),
            "nuscenes": tables,
            "materials": [repr(m) for m in MATERIALS],
            "actors": [repr(a) for a in ACTOR_CLASSES.values()],
        }
        return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:12]

    spec_dict = asdict(spec)
    for field in ("val_sequences", "extra_train_sequences"):
        if not spec_dict[field]:  # keeps the keys of specs from before the field existed
            del spec_dict[field]
    payload = json.dumps(
        {
            "spec": spec_dict,
            "simulator": SIMULATOR_VERSION,
            "config": SimConfig().as_dict(),
            "materials": [repr(m) for m in MATERIALS],
            "actors": [repr(a) for a in ACTOR_CLASSES.values()],
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:12]


def builtin_root(name: str = "sim-default", cache_dir: str | os.PathLike | None = None, progress: bool = True) -> Path:
    """Root of the built-in dataset ``name``, generated into the cache on first use.

    The dataset lives in ``<cache>/<name>-<spec_key>``; it is generated into a temporary
    sibling folder (``<name>-<spec_key>.tmp-<pid>-<random>``) and renamed into place only
    when complete; a concurrent process that finished first wins, and temp folders of
    interrupted runs older than a day are deleted.
    """
    if name not in BUILTIN:
        raise ValueError(f"name: unknown built-in dataset {name!r}; choose one of {sorted(BUILTIN)}")
    spec = BUILTIN[name]
    base = globals()["cache_dir"](cache_dir)
    final = base / f"{name}-{spec_key(spec)}"
    marker = ("data", "sequences.json") if spec.format == "radarscenes" else (spec.version, "scene.json")
    if final.joinpath(*marker).is_file():
        return final
    base.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(base)
    if spec.format == "nuscenes":
        from radar_pyg.sim.dataset import simulate_nuscenes

        with atomic_dir(final, keep_existing=lambda p: p.joinpath(*marker).is_file()) as tmp:
            simulate_nuscenes(
                tmp,
                spec.scenes + spec.val_scenes,
                spec.seed,
                duration=spec.duration,
                version=spec.version,
                categories=spec.categories,
                progress=progress,
            )
        return final
    from radar_pyg.sim import simulate_radarscenes

    with atomic_dir(final, keep_existing=lambda p: p.joinpath(*marker).is_file()) as tmp:
        simulate_radarscenes(
            tmp,
            spec.total,
            spec.duration,
            spec.seed,
            categories=spec.categories,
            progress=progress,
        )
    return final


_ROOT_FIX = "give the RadarScenes folder that contains data/, or no root for the built-in simulated data"


def resolve_root(root: str | os.PathLike | None, builtin: str = "sim-default") -> Path:
    """``None`` -> :func:`builtin_root` (``builtin``); a path -> that path, if it is a
    RadarScenes root (holds ``data/sequences.json``, or is the ``data`` folder itself).

    A path that does not exist or is not a RadarScenes root raises
    :class:`~radar_pyg.io.errors.DatasetFormatError`; it is never replaced by simulated data.
    """
    if root is None:
        return builtin_root(builtin)
    path = Path(root).expanduser()
    if not path.exists():
        raise DatasetFormatError(path, "dataset root not found", _ROOT_FIX)
    if (path / "data" / "sequences.json").is_file() or (path / "sequences.json").is_file():
        return path
    raise DatasetFormatError(path, "not a RadarScenes root (no data/sequences.json)", _ROOT_FIX)
