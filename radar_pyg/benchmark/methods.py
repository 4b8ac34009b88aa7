"""What the benchmark runs: a *method* is a config file run by an entry point; ``--data`` is a data piece.

* :func:`resolve_method`: ``radar_dgcnn`` is ``<experiments>/radar_dgcnn.yaml`` (then
  ``<experiments>/clustering/<name>.yaml``); with the data's format known (``--data``),
  that format's variant ``<experiments>/<format>/<name>.yaml`` comes first where there is
  one (``experiments/nuscenes/radar_dgcnn.yaml``: the method file with a setting of its
  own on nuScenes), under the same name, so the tables of both datasets line up;
  ``NAME=path.yaml`` or a ``.yaml`` path names a config directly (its stem is the name).
* :data:`ENTRY_POINTS` is the extension point for other entry points: an
  :class:`EntryPoint` says which ``python -m`` module runs a config and how that module
  takes the seed, the data piece, the fold and the run folder. Every point-wise method
  today (``experiments/<method>.yaml``) and the GCN cluster classifiers run through
  ``radar_pyg.fit`` (:data:`FIT`, resumable from ``last.ckpt``); a config with a top-level
  ``classifier`` key (a scikit-learn cluster classifier) through ``radar_pyg.cluster``
  (:data:`CLUSTER`, fitted in one call: restarted, never resumed). :func:`entry_point_of`
  picks one by the config's content.
* :func:`data_override`: ``--data radarscenes`` keeps each method's own data piece (the
  built-in simulated RadarScenes data of the quick profiles), ``nuscenes`` gives
  ``experiments/data/nuscenes.yaml`` (the built-in simulated nuScenes dataroot), a folder
  is read for its format (:func:`radar_pyg.data.sources.detect_source`) and gives that
  format's piece plus ``--data.init_args.root``, a ``.yaml`` file is a data piece of your own.
  Pieces are given after the method's ``--config`` (jsonargparse merges them key by key, the
  way the README composes ``--data experiments/data/nuscenes.yaml``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import yaml

REPO = Path(__file__).resolve().parents[2]
EXPERIMENTS = REPO / "experiments"
BUILTIN_DATA = ("radarscenes", "nuscenes")


class BenchmarkError(ValueError):
    """A bad benchmark input; its message is one line naming the input and the fix."""


@dataclass(frozen=True)
class EntryPoint:
    """How one ``python -m <module>`` runs a method's config for one job.

    Attributes:
        module: the module run as ``python -m``.
        seed_option: the option that seeds the run.
        resumable: the run writes ``checkpoints/last.ckpt`` and takes ``--ckpt_path``.
        defaults: options given before the user's overrides (which can change them): the
            runner's display is the progress, so a job's log holds no progress bar.
    """

    module: str
    seed_option: str
    resumable: bool
    defaults: tuple[str, ...] = ()

    def data_args(self, data_key: str, piece: Optional[str], root: Optional[str]) -> list[str]:
        """The options selecting the data: the piece, then its root."""
        out = [f"--{data_key}", piece] if piece else []
        return out + ([f"--{data_key}.init_args.root", root] if root else [])


FIT = EntryPoint(
    "radar_pyg.fit", "--seed_everything", resumable=True, defaults=("--trainer.enable_progress_bar", "false")
)
CLUSTER = EntryPoint("radar_pyg.cluster", "--seed", resumable=False)
ENTRY_POINTS = {"fit": FIT, "cluster": CLUSTER}
"""Name -> :class:`EntryPoint`; add one here for a new kind of method."""


@dataclass(frozen=True)
class Method:
    """One row of the tables: ``name``, its ``config`` file, the :class:`EntryPoint` that
    runs it and the config key of its RadarDataModule (``data``, or
    ``data.init_args.windows`` for a data module that wraps one)."""

    name: str
    config: str
    entry: EntryPoint = field(default=FIT)
    data_key: str = "data"


def _load_yaml(path: Path) -> dict:
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise BenchmarkError(f"--methods: cannot read {path} ({type(err).__name__}); give a YAML config") from None
    if not isinstance(doc, dict):
        raise BenchmarkError(f"--methods: {path} is not a YAML mapping of options; give a radar_pyg config")
    return doc


def entry_point_of(doc: dict) -> EntryPoint:
    """:data:`CLUSTER` for a config with a top-level ``classifier`` (radar_pyg.cluster), else :data:`FIT`."""
    return CLUSTER if "classifier" in doc else FIT


def data_key_of(doc: dict, config: Path) -> str:
    """``data.init_args.windows`` when the config's data module wraps a RadarDataModule under
    ``windows`` (the cluster data module), else ``data``."""
    data = doc.get("data")
    if isinstance(data, str):
        try:
            data = yaml.safe_load((config.parent / data).read_text())
        except (OSError, yaml.YAMLError):
            return "data"
    if isinstance(data, dict) and isinstance(data.get("init_args"), dict) and "windows" in data["init_args"]:
        return "data.init_args.windows"
    return "data"


def resolve_method(spec: str, experiments: Path = EXPERIMENTS, data_format: Optional[str] = None) -> Method:
    """The :class:`Method` of ``spec`` (module docstring); an unknown one is a :class:`BenchmarkError`.
    ``data_format`` (``"radarscenes"`` / ``"nuscenes"`` / None): a name's variant for that
    format, ``<experiments>/<data_format>/<name>.yaml``, is taken first where it exists."""
    spec = spec.strip()
    name, _, path = spec.partition("=") if "=" in spec else ("", "", spec)
    if path.endswith((".yaml", ".yml")):
        config = Path(path)
        if not config.is_file():
            raise BenchmarkError(f"--methods {spec}: no such config file {config}")
        name = name or config.stem
    else:
        name = name or path
        candidates = [experiments / f"{path}.yaml", experiments / "clustering" / f"{path}.yaml"]
        if data_format:
            candidates.insert(0, experiments / data_format / f"{path}.yaml")
        found = [p for p in candidates if p.is_file()]
        if not found:
            known = sorted(p.stem for p in experiments.glob("*.yaml"))
            raise BenchmarkError(
                f"--methods: unknown method '{path}' (no {experiments}/{path}.yaml); choose among {', '.join(known)} "
                "or give NAME=path/to/config.yaml"
            )
        config = found[0]
    if not name.replace("_", "").replace("-", "").isalnum():
        raise BenchmarkError(f"--methods {spec}: method name '{name}' must be letters, digits, '_' or '-'")
    doc = _load_yaml(config)
    return Method(name, str(config.resolve()), entry_point_of(doc), data_key_of(doc, config))


def resolve_methods(specs: str, experiments: Path = EXPERIMENTS, data_format: Optional[str] = None) -> list[Method]:
    """Comma-separated method specs, each once (module docstring; ``data_format``: :func:`resolve_method`)."""
    methods = [resolve_method(s, experiments, data_format) for s in specs.split(",") if s.strip()]
    if not methods:
        raise BenchmarkError("--methods: give at least one method, e.g. --methods radar_dgcnn,dgcnn")
    names = [m.name for m in methods]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise BenchmarkError(f"--methods: '{dup[0]}' is given twice; name each config once (NAME=path.yaml)")
    return methods


@dataclass(frozen=True)
class DataChoice:
    """``--data`` resolved: ``name`` (as given), the data ``piece`` (None: the method's own)
    and ``root`` (None: built-in simulated data); ``format`` is radarscenes / nuscenes / None
    (a piece of your own: whatever it reads)."""

    name: str
    piece: Optional[str]
    root: Optional[str]
    format: Optional[str]


def data_override(data: str, experiments: Path = EXPERIMENTS) -> DataChoice:
    """The :class:`DataChoice` of ``--data`` (module docstring); else a :class:`BenchmarkError`."""
    if data == "radarscenes":
        return DataChoice(data, None, None, "radarscenes")
    if data == "nuscenes":
        return DataChoice(data, str((experiments / "data" / "nuscenes.yaml").resolve()), None, "nuscenes")
    path = Path(data).expanduser()
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise BenchmarkError(f"--data {data}: no such data piece; give radarscenes, nuscenes, a root or a YAML")
        return DataChoice(data, str(path.resolve()), None, None)
    if not path.exists():
        raise BenchmarkError(
            f"--data {data}: unknown data (not radarscenes, nuscenes, nor an existing folder); "
            "give radarscenes, nuscenes, a RadarScenes / nuScenes root or a data piece .yaml"
        )
    from radar_pyg.data.sources import detect_source
    from radar_pyg.io.errors import DatasetFormatError

    try:
        source = detect_source(str(path), "sim-default")
    except DatasetFormatError as err:
        raise BenchmarkError(f"--data {data}: {err}") from None
    piece = experiments / "data" / ("nuscenes.yaml" if source.format == "nuscenes" else "radarscenes.yaml")
    return DataChoice(data, str(piece.resolve()), str(path.resolve()), source.format)
