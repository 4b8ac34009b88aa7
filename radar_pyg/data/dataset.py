"""RadarScenesWindows: the windows of a RadarScenes root, processed once into a keyed cache.

``RadarScenesWindows(root, sequences=None, window_ms=500, stride_ms=None, mapping=...,
pre_transform=None, transform=None, cache_dir=None, num_workers=None, odometry="interpolate")``
is a PyG ``Dataset`` of one ``Data`` per window (``window_to_data``, then ``pre_transform``),
in sequence order, then window order; ``transform`` is applied at every access.

* Nothing is written under ``root``. Processing happens once, in the constructor, in
  parallel over sequences (``num_workers`` processes, default ``min(4, cpu_count)``; 0 or 1:
  serial); a worker streams its sequence window by window to disk, so neither a sequence
  nor the dataset is ever held in memory. Each processing process runs one torch thread
  (serial processing: the calling process, for the duration, its thread count restored
  afterwards): N processes already fill N cores, and more threads only contend.
* Cache (``cache_dir``, else ``$RADAR_PYG_CACHE/processed``, else
  ``~/.cache/radar_pyg/processed``: :func:`default_cache_dir`)::

      <cache_dir>/<root name>-<params key>/params.json
      <cache_dir>/<root name>-<params key>/<sequence>-<raw key>/{meta.json, 000000.pt, ...}

  *params key* hashes every processing parameter: resolved root path, ``window_ms``, ``odometry``,
  ``stride_ms``, the mapping (name, names, table), ``repr(pre_transform)`` (addresses
  stripped: give transforms a repr that states every parameter, as radar_pyg's do), the
  source of the code it runs (:func:`~radar_pyg.data.cache.code_hashes`: an edited transform
  is a new key), :data:`CACHE_FORMAT_VERSION` and ``radar_pyg.__version__``. *raw key*
  hashes size and mtime (ns) of the sequence's ``radar_data.h5`` and ``scenes.json`` and of
  ``sensors.json``; it is per sequence so that a changed sequence is reprocessed alone. Any
  change gives a new path: stale data is never read.
* Atomicity: a sequence is written into ``<sequence>-<raw key>.tmp-<pid>-<random>/`` and
  renamed (``os.replace``) once its last window and ``meta.json`` are written. A folder is
  trusted only if ``meta.json`` has the expected format and raw key and every listed window
  file exists with its recorded size, else it is reprocessed. ``.tmp-`` folders of
  interrupted runs are never read (and are deleted after a day).
* One file per window, not per sequence: training shuffles windows across sequences, so a
  per-sequence file would be loaded whole for nearly every access (an LRU of them would
  thrash); a window file loads in about a millisecond and the OS page cache serves repeats.
  ``meta.json`` also holds per-sequence class counts and feature moments, so class weights
  and standardisation statistics need no window to be loaded.
* A window file is ``torch.save({"cls": "<module>:<qualname>", "store": data.to_dict(),
  "packed": {key: [n, joined]}})`` (lists of ``str`` such as ``uuid`` joined into one string:
  the safe unpickler is slow on many small objects), read with
  ``torch.load(weights_only=True)``: attributes a ``pre_transform`` adds must be tensors,
  numbers, strings or lists/dicts of those.

PyG's ``raw_file_names``/``download``/``process`` machinery is sidestepped: it wants
``<root>/raw`` and ``<root>/processed`` in one folder (it would write into the user's
dataset), skips processing whenever the processed file names exist, and only *warns* when
``pre_transform`` changed (a stale cache would be used). ``transform``, ``len``/``get``,
``index_select`` and slicing behave as in PyG.

The cache machinery (keys, window files, atomic folders, ``meta.json`` checks, temp
cleanup) lives in :mod:`radar_pyg.data.cache`, the processing of one sequence (the worker
job, the process pool) in :mod:`radar_pyg.data.processing`; this module decides what to
process and indexes the result.
"""

from __future__ import annotations

import bisect
import copy
import json
import logging
import os
import pickle
import sys
import time
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
import torch
from torch_geometric.data import Data, Dataset

import radar_pyg
from radar_pyg._atomic import atomic_write_bytes, remove_stale_temps
from radar_pyg._validate import check_choice, check_int, check_real
from radar_pyg.classes import ClassMapping, get_mapping
from radar_pyg.data.cache import (
    CACHE_FORMAT_VERSION,
    accumulate_moments,
    code_hashes,
    default_cache_dir,
    load_window,
    mapping_key,
    params_hash,
    raw_key,
    read_valid_meta,
    remove_stale_versions,
    stable_repr,
)
from radar_pyg.data.processing import WorkerTraceback, run_jobs
from radar_pyg.io.errors import DatasetFormatError
from radar_pyg.io.odometry import ODOMETRY_MODES

log = logging.getLogger(__name__)


class RadarScenesWindows(Dataset):
    """The windows of a RadarScenes root as a cached PyG dataset (see the module docstring).

    Args:
        root: the RadarScenes root (the folder holding ``data/sequences.json``).
        sequences: names to include (default: every sequence of ``sequences.json``).
        window_ms, stride_ms: window length and step (``stride_ms=None``: = ``window_ms``).
        mapping: a :class:`ClassMapping` or its name (``radar_pyg.classes.MAPPINGS``).
        pre_transform: deterministic, applied once per window before caching (intended:
            RadiusGraph -> NodeDegree -> GraphFourierFeatures on the full window).
        transform: applied at every access (FixedPoints, graph, features, augmentation).
        cache_dir: base folder of the cache (default :func:`default_cache_dir`).
        num_workers: processes for processing (None: ``min(4, cpu_count)``; 0/1: serial).
        force_reload: reprocess the selected sequences even if cached.
        odometry: the ego pose of a window's reference scan, ``"interpolate"`` (to the scan's
            timestamp) or ``"index"`` (the scan's ``odometry_index`` row, as the official
            helper): :mod:`radar_pyg.io.odometry`. Part of the params key.

    Attributes: ``cache_path`` (the keyed folder), ``sequence_names``, ``window_counts``,
    ``processed_sequences`` (those processed by this construction), ``mapping``,
    ``num_classes``, ``class_names``.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        sequences: Sequence[str] | None = None,
        window_ms: float = 500,
        stride_ms: float | None = None,
        mapping: str | ClassMapping = "radarscenes_benchmark",
        pre_transform: Callable[[Data], Data] | None = None,
        transform: Callable[[Data], Data] | None = None,
        cache_dir: str | os.PathLike | None = None,
        num_workers: int | None = None,
        force_reload: bool = False,
        log: bool = True,
        odometry: str = "interpolate",
    ) -> None:
        from radar_pyg.io.radarscenes import RadarScenesRoot

        # root=None: PyG must not create raw/processed folders or start its own processing.
        super().__init__(None, transform=transform, pre_transform=pre_transform, log=log)
        window_ms = check_real(window_ms, "window_ms", 0, low_open=True, unit="ms")
        stride_ms = check_real(stride_ms, "stride_ms", 0, low_open=True, allow_none=True, unit="ms")
        num_workers = check_int(num_workers, "num_workers", minimum=0, allow_none=True)
        self.raw_root = Path(root).expanduser().resolve()
        self.root = str(self.raw_root)
        self.radarscenes = RadarScenesRoot(self.raw_root)
        available = list(self.radarscenes.sequences())
        names = available if sequences is None else list(dict.fromkeys(sequences))
        unknown = [s for s in names if s not in set(available)]
        if unknown:
            raise ValueError(
                f"sequences: {unknown[:5]} not in {self.radarscenes.data_dir / 'sequences.json'}; "
                "pass names listed there"
            )
        self.sequence_names: list[str] = names
        self.window_ms, self.stride_ms = window_ms, stride_ms
        self.mapping = get_mapping(mapping) if isinstance(mapping, str) else mapping
        self.odometry = check_choice(odometry, "odometry", ODOMETRY_MODES)
        self.num_workers = min(4, os.cpu_count() or 1) if num_workers is None else num_workers
        self.params = {
            "format": CACHE_FORMAT_VERSION,
            "radar_pyg": radar_pyg.__version__,
            "root": str(self.raw_root),
            "window_ms": self.window_ms,
            "stride_ms": self.stride_ms,
            "mapping": mapping_key(self.mapping),
            "pre_transform": stable_repr(pre_transform),
            "odometry": self.odometry,
            "pre_transform_code": code_hashes(pre_transform),
        }
        self._open_keyed_cache(cache_dir, self.raw_root.name, force_reload)

    # ------------------------------------------------------------------ processing
    _UNIT = "sequence"  # what the log lines call one drive

    def _open_keyed_cache(self, cache_dir, prefix: str, force_reload: bool) -> None:
        """Open the cache folder ``<cache_dir>/<prefix>-<hash of params>`` (its key: the
        params, :func:`params_hash`), process the drives it lacks and index the windows."""
        base = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
        self.cache_path = base / f"{prefix}-{params_hash(self.params)}"
        self.processed_sequences: list[str] = []
        self._metas: dict[str, dict] = {}
        self._dirs: dict[str, Path] = {}
        self._prepare(force_reload)
        counts = [self._metas[s]["num_windows"] for s in self.sequence_names]
        self.window_counts: dict[str, int] = dict(zip(self.sequence_names, counts))
        self._offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def _open_cache(self) -> None:
        """Create the cache folder (one-line error if it cannot be), write its ``params.json``
        once, remove temp files of interrupted runs."""
        try:
            self.cache_path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise DatasetFormatError(
                self.cache_path,
                f"cannot create the cache folder ({err.strerror})",
                "pass a writable cache_dir or set $RADAR_PYG_CACHE",
            ) from None
        params_file = self.cache_path / "params.json"
        if not params_file.exists():
            atomic_write_bytes(params_file, json.dumps(self.params, indent=1).encode())
        remove_stale_temps(self.cache_path)

    def _raw_keys(self) -> dict[str, str]:
        """Per drive, the key of the raw files its cached windows come from (the suffix of
        its cache folder: a changed file is processed again)."""
        return {name: raw_key(self.radarscenes.data_dir, name) for name in self.sequence_names}

    def _job(self, name: str, raw: str, final: Path) -> dict:
        """The processing job of one drive (:func:`radar_pyg.data.processing.run_jobs`)."""
        return {
            "root": str(self.raw_root),
            "sequence": name,
            "raw": raw,
            "final_dir": str(final),
            "window_ms": self.window_ms,
            "stride_ms": self.stride_ms,
            "mapping": self.mapping,
            "pre_transform": self.pre_transform,
            "odometry": self.odometry,
        }

    def _prepare(self, force_reload: bool) -> None:
        self._open_cache()
        jobs = []
        for name, raw in self._raw_keys().items():
            final = self.cache_path / f"{name}-{raw}"
            self._dirs[name] = final
            meta = None if force_reload else read_valid_meta(final, raw)
            if meta is not None:
                self._metas[name] = meta
                continue
            jobs.append(self._job(name, raw, final))
        if not jobs:
            return
        workers, start = max(1, min(self.num_workers, len(jobs))), time.time()
        what = f"{len(jobs)} {self._UNIT}(s)"
        self._say(f"processing {what} of {self.raw_root} into {self.cache_path} with {workers} process(es)")
        if workers > 1:
            try:
                pickle.dumps(self.pre_transform)
            except Exception as err:
                raise ValueError(
                    f"pre_transform {stable_repr(self.pre_transform)} cannot be sent to worker "
                    f"processes ({err}); define it at module level or pass num_workers=0"
                ) from None
        run_jobs(jobs, workers, self._take_result)
        self._say(f"processed {what} in {time.time() - start:.1f} s")

    def _say(self, message: str) -> None:
        log.info(message)
        if self.log and "PYTEST_CURRENT_TEST" not in os.environ:  # as PyG's "Processing..."
            print(f"radar_pyg: {message}", file=sys.stderr)

    def _take_result(self, job: dict, result: dict) -> None:
        name = job["sequence"]
        if "error" in result:  # the worker's own error, with its traceback as the cause
            err, where = result["error"], f"processing sequence {name} of {self.raw_root}"
            if hasattr(err, "add_note"):  # Python >= 3.11
                err.add_note(f"raised while {where}")
            raise err from WorkerTraceback(f"{where} failed:\n{result['traceback']}")
        self._metas[name] = result["ok"]
        self.processed_sequences.append(name)
        remove_stale_versions(self.cache_path, name, keep=Path(job["final_dir"]))

    # ------------------------------------------------------------------ PyG API
    @property
    def raw_dir(self) -> str:
        return str(self.radarscenes.data_dir)

    @property
    def processed_dir(self) -> str:
        return str(self.cache_path)

    @property
    def num_classes(self) -> int:  # PyG's default would iterate over the whole dataset
        return self.mapping.num_classes

    @property
    def class_names(self) -> list[str]:
        return list(self.mapping.names)

    def len(self) -> int:
        return int(self._offsets[-1])

    def locate(self, idx: int) -> tuple[str, int]:
        """``(sequence, k)``: the k-th cached window of that sequence for raw index ``idx``."""
        if not 0 <= idx < self.len():
            raise IndexError(f"window index {idx} out of range 0..{self.len() - 1}")
        s = bisect.bisect_right(self._offsets, idx) - 1
        return self.sequence_names[s], int(idx - self._offsets[s])

    def window_path(self, idx: int) -> Path:
        name, k = self.locate(idx)
        return self._dirs[name] / f"{k:06d}.pt"

    _memory: dict[int, Data] | None = None  # keep_in_memory(): raw index -> window as loaded

    def keep_in_memory(self) -> "RadarScenesWindows":
        """From now on, hold each window of this view in memory after its first load, and
        return a shallow copy of it (``copy.copy``, as PyG's ``InMemoryDataset.get``) at every
        access: ``transform`` may set and delete attributes of what it gets, never the held
        window's (in-place edits of its tensors would reach it; radar_pyg's transforms make
        none). Each window is read once instead of at every access (one epoch: every
        training window once); memory: about the window files' size. Views made by
        :meth:`subset` afterwards share what this one holds. Returns ``self``."""
        self._memory = {}
        return self

    def get(self, idx: int) -> Data:
        if self._memory is None:
            return load_window(self.window_path(idx))
        data = self._memory.get(idx)
        if data is None:
            data = self._memory[idx] = load_window(self.window_path(idx))
        return copy.copy(data)

    # ------------------------------------------------------------------ sequences
    def indices_of(self, sequences: Iterable[str]) -> list[int]:
        """Raw indices of every window of the given sequences (in dataset order)."""
        wanted = {m["sequence"] for m in self._metas_of(sequences)}
        return [
            i
            for s, name in enumerate(self.sequence_names)
            if name in wanted
            for i in range(int(self._offsets[s]), int(self._offsets[s + 1]))
        ]

    def subset(self, sequences: Iterable[str], transform: Callable | None = None) -> "RadarScenesWindows":
        """A view of the windows of ``sequences`` with its own ``transform`` (no copying of data)."""
        view = copy.copy(self)
        view._indices = self.indices_of(sequences)
        view.transform = transform
        return view

    def drive_windows(self, sequence: str):
        """The sliding windows of a whole drive, read anew from the raw files with this
        dataset's ``window_ms``, mapping and odometry: one per scan time, holding the last
        ``window_ms`` (:func:`radar_pyg.io.radarscenes.scan_windows`), what
        :mod:`radar_pyg.stream` labels. The sequence file is read here; the windows are made
        as they are asked for."""
        from radar_pyg.io.radarscenes import read_sequence, scan_windows

        self._metas_of([sequence])  # a one-line error for a sequence not in this dataset
        seq = read_sequence(self.raw_root, sequence, decode_strings=False)
        return scan_windows(seq, self.window_ms, self.mapping, odometry=self.odometry)

    def _metas_of(self, sequences: Iterable[str] | None) -> list[dict]:
        names = self.sequence_names if sequences is None else list(sequences)
        unknown = [n for n in names if n not in self._metas]
        if unknown:
            raise ValueError(f"sequences {unknown[:5]} are not in this dataset ({self.raw_root})")
        return [self._metas[n] for n in names]

    def class_counts(self, sequences: Iterable[str] | None = None) -> torch.Tensor:
        """Histogram ``[C]`` (long) of ``y`` over the cached windows of ``sequences`` (default all).

        Read from ``meta.json`` (no window is loaded); overlapping windows count a detection
        once per window, as training sees it.
        """
        total = np.zeros(self.num_classes, dtype=np.int64)
        for meta in self._metas_of(sequences):
            total += np.asarray(meta["class_counts"], dtype=np.int64)
        return torch.from_numpy(total)

    def feature_moments(self, sequences: Iterable[str] | None = None) -> dict[str, tuple[int, list, list]]:
        """``{attr: (count, column sums, column sums of squares)}`` of every numeric node
        attribute over the scored nodes of the cached (full, pre-transformed) windows of
        ``sequences``, from ``meta.json``: ``mean = sum / count``, ``var = sumsq / count - mean**2``.
        """
        total: dict[str, list] = {}
        for meta in self._metas_of(sequences):
            for key, (n, s, sq) in meta["moments"].items():
                accumulate_moments(total, key, n, s, sq)
        return {k: (v[0], v[1], v[2]) for k, v in total.items()}

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({len(self)} windows, {len(self.sequence_names)} sequences, "
            f"root={self.raw_root}, cache={self.cache_path})"
        )
