"""RadarDataModule: RadarScenes or nuScenes windows as train / val / test / predict loaders.

The dataset is read from ``root`` (:mod:`radar_pyg.data.sources` tells the format from
its files): a RadarScenes root gives :class:`RadarScenesWindows`, a nuScenes dataroot
:class:`~radar_pyg.data.nuscenes_dataset.NuScenesWindows` (one window per key frame; the
reader's options: ``nuscenes``); ``root=None`` is the built-in simulated dataset ``builtin``
(:data:`radar_pyg.data.builtin.BUILTIN`, generated on first use). No ``dataset`` switch:
``mapping`` and ``num_points`` left None take the format's thesis values (RadarScenes
``radarscenes_benchmark``, 3072 points; nuScenes ``nuscenes_thesis``, Table A.2's 4
classes, 625 points); a mapping of the other format is a one-line error.

Splits are by sequence (a nuScenes scene), never by window (:mod:`radar_pyg.data.splits`,
which states the rules): **test** = the official ``"validation"`` sequences of
``data/sequences.json`` (nuScenes: the scenes of the devkit's ``val`` / ``mini_val`` list);
**train / val** = the official ``"train"`` ones, val being ``val_sequences``, by default the
built-in dataset's own validation drives (:attr:`radar_pyg.data.builtin.SimSpec.val_names`,
when ``root`` is None and no fold is given), else a seeded ``val_fraction`` share or fold
``fold`` of ``num_folds``; ``test_fold`` cross-validates by sequence over both categories
(thesis Sec. 5.7.4.1); **predict** = the test sequences.

Per window (:mod:`radar_pyg.data.pipeline`): the graph features the feature list needs
(``deg``, ``spread``, ``gft_*``) cached once on the full window, so they are exact on the
original cloud; at each access ``FixedPoints`` (train: ``train_num_points``,
``train_selection``, random each time; val / test / predict: ``num_points``,
``eval_selection``, seeded per window; ``eval_draws`` of them, :mod:`radar_pyg.data.draws`)
``-> RadiusGraph -> AssembleFeatures``, then ``RadarAugmentation`` on training windows if
``augment``.

With ``standardize`` the columns of ``x`` are standardised by the mean / std of the
*train split* (every cached detection once, from the cache's ``meta.json``). Class weights
(thesis Eq. 5.1, or another ``class_weighting``) come from the train split's labels (``meta.json``, no window loaded):
``class_weights`` (float Tensor [C]) after :meth:`setup`. ``num_classes``,
``class_names`` and ``num_features`` are known at construction (for LightningCLI links).

``prepare_data`` does the one-time processing (the processed-window cache); ``setup``
re-opens the cache (cheap) and builds the splits. Distributed runs: :mod:`radar_pyg.data.loaders`
(every evaluation window on one process, so torchmetrics' sync counts each detection once).
"""

from __future__ import annotations

import torch
from lightning import LightningDataModule
from torch_geometric.loader import DataLoader

from radar_pyg._validate import check_choice, check_int, check_real
from radar_pyg.classes import get_mapping
from radar_pyg.data.builtin import BUILTIN
from radar_pyg.data.cache import feature_mean_std
from radar_pyg.data.class_weights import WEIGHTINGS, weights_by_name
from radar_pyg.data.dataset import RadarScenesWindows
from radar_pyg.data.draws import EvalDraws, draw_seed
from radar_pyg.data.loaders import EvalDistributedSampler, LoaderWorkerInit, window_loader
from radar_pyg.data.loaders import distributed_rank_world as _distributed_rank_world
from radar_pyg.data.nuscenes_dataset import NUSCENES_DEFAULTS, NuScenesOptions, reader_kwargs
from radar_pyg.data.pipeline import access_transform, cached_transform
from radar_pyg.data.sampling import class_presence, repeat_factors
from radar_pyg.data.sources import (
    DEFAULT_MAPPING,
    DEFAULT_NUM_POINTS,
    check_mapping,
    detect_source,
    official_categories,
    open_windows,
    split_source,
    static_class,
)
from radar_pyg.data.splits import TEST_CATEGORY, TRAIN_CATEGORY, split_sequences
from radar_pyg.data.transfer import move_batch
from radar_pyg.io.odometry import ODOMETRY_MODES

__all__ = [
    "RadarDataModule",
    "split_sequences",
    "EvalDistributedSampler",
    "LoaderWorkerInit",
    "TRAIN_CATEGORY",
    "TEST_CATEGORY",
]

_SELECTIONS = ("label", "proxy", "random")
SAMPLINGS = ("uniform", "repeat_factor")


class RadarDataModule(LightningDataModule):
    """RadarScenes, nuScenes or the built-in simulated data as Lightning loaders (module docstring).

    Args:
        root: a RadarScenes root (the folder holding ``data/``) or a nuScenes dataroot (the
            folder holding ``v1.0-*/``); ``None``: built-in simulated data.
        builtin: which built-in simulated dataset ``root=None`` means: ``"sim-default"``
            (16 sequences of 30 s), ``"sim-default-4x"`` / ``"sim-default-8x"`` (the same
            plus 36 / 84 training drives), ``"sim-small"`` (4 x 15 s) or ``"sim-tiny"``
            (2 x 4 s, tests),
            RadarScenes format; ``"sim-nuscenes-default"`` (16 scenes of 20 s) or
            ``"sim-nuscenes-tiny"`` (3 x 4 s, tests), nuScenes dataroots; the keys of
            :data:`radar_pyg.data.builtin.BUILTIN`. Ignored when ``root`` is given.
        version: nuScenes version folder (``"v1.0-mini"``, ``"v1.0-trainval"``); ``None``: the
            only one in the dataroot. Not used for RadarScenes.
        window_ms, stride_ms: window length and step (``None``: non-overlapping; nuScenes:
            one window per key frame, ``stride_ms`` must be None).
        nuscenes: the nuScenes reader's options (radar point filters, box growth, reference
            radar): :class:`~radar_pyg.data.nuscenes_dataset.NuScenesOptions`, YAML
            ``nuscenes: {dynprop_states: [0, 2, 6], box_scale: 1.0}`` (a dict is accepted
            too). Part of the cache key. For nuScenes data only.
        odometry: ego pose of a window's reference scan, ``"interpolate"`` (to the scan
            timestamp) or ``"index"`` (the official helper's ``odometry_index`` row):
            :mod:`radar_pyg.io.odometry`. RadarScenes only (nuScenes: the sweeps' ego poses).
        mapping: class mapping name (``radar_pyg.classes.MAPPINGS``); ``None``: the format's
            (``radarscenes_benchmark``; nuScenes ``nuscenes_thesis``, thesis Table A.2).
        num_points: points per window after FixedPoints; ``None``: the thesis's count of the
            format (RadarScenes 3072, nuScenes 625).
        train_num_points: points per *training* window (``None``: ``num_points``); val, test
            and predict keep ``num_points``. Fewer training points make a step cheaper (the
            dynamic kNN is quadratic in them); the selection keeps the non-static-looking
            points first, so the road users of a window survive it.
        features: preset of ``radar_pyg.transforms.FEATURE_PRESETS`` or a list of attributes.
        velocity: the velocity attribute ``v`` of the features (and of the GFT).
        standardize: standardise ``x`` by the train split's per-column mean / std.
        position_scale: with ``standardize``, divide the position columns (``pos_x/y/z``)
            by this one length (m) instead of their own std (their mean is still
            subtracted): ``x' = (x - mean_x) / position_scale``, so the offsets ``p_j - p_i``
            of a neighbourhood (what EdgeConv's theta sees, Eq. 5.7) are in units of it.
            ``None``: their std (measured: docs/learning.md, "More factors").
        radius, sigma: radius graph (m) and Gaussian weight width (thesis Eqs. 5.2, 5.3).
        gft_method: method of ``GraphFourierFeatures``.
        batch_size, num_workers: loaders (persistent workers when ``num_workers > 0``, one
            torch thread each; distributed val/test/predict: :class:`EvalDistributedSampler`).
        in_memory: hold the *training* windows in memory after their first load
            (:meth:`RadarScenesWindows.keep_in_memory`): each is read from the cache once per
            fit instead of once per epoch (sim-default: 0.13 GB more peak memory for its 720;
            each loader worker holds its own). Val / test read theirs at every pass.
        train_sampling, repeat_threshold: how training windows are drawn: ``"uniform"`` (a
            shuffle of all) or ``"repeat_factor"`` (:mod:`radar_pyg.data.sampling`: windows
            with a class present in fewer than ``repeat_threshold`` of them drawn more often,
            with replacement).
        val_fraction, fold, num_folds, seed: the split (:func:`split_sequences`); ``seed``
            also seeds the evaluation FixedPoints.
        test_fold: cross-validation by sequence: fold ``test_fold`` of ``num_folds`` of all
            sequences is test (thesis Sec. 5.7.4.1; :func:`split_sequences`); ``None``: the
            official test split. Not with ``fold``.
        val_sequences: names of ``"train"`` sequences to validate on (then ``val_fraction``
            is not used). ``None``: the built-in dataset's validation drives when ``root``
            is None, ``fold`` and ``test_fold`` are None and the spec has them (sim-default: sequence_17 ...
            sequence_20), else ``val_fraction``.
        augment: the thesis augmentation on train batches.
        class_weighting: the ``class_weights`` given to the loss, from the train split's
            label counts: ``"eq5.1"`` (thesis Eq. 5.1, default), ``"balanced"``
            (``n / (C * h_c)``, as the difficulty baselines), ``"sqrt_balanced"`` (its square root)
            or ``"none"`` (all ones).
        train_selection, eval_selection: FixedPoints mode (``"label"``, ``"proxy"``,
            ``"random"``) for train and for val/test/predict (keep eval label-free).
        eval_draws: K seeded selections of each val / test / predict window, their class
            probabilities averaged per detection (:mod:`radar_pyg.data.draws`); 1: one.
        cache_dir: processed cache base folder (default: see :mod:`radar_pyg.data.dataset`).
        process_workers: processes for the one-time processing (None: ``min(4, cpus)``).
    """

    def __init__(
        self,
        root: str | None = None,
        builtin: str = "sim-default",
        version: str | None = None,
        window_ms: float = 500.0,
        stride_ms: float | None = None,
        nuscenes: NuScenesOptions = NUSCENES_DEFAULTS,
        odometry: str = "interpolate",
        mapping: str | None = None,
        num_points: int | None = None,
        train_num_points: int | None = None,
        features: str | list[str] = "thesis",
        velocity: str = "vr_compensated",
        standardize: bool = True,
        position_scale: float | None = None,
        radius: float = 1.0,
        sigma: float = 0.5,
        gft_method: str = "chebyshev",
        batch_size: int = 4,
        num_workers: int = 2,
        in_memory: bool = False,
        train_sampling: str = "uniform",
        repeat_threshold: float = 0.3,
        val_fraction: float = 0.1,
        fold: int | None = None,
        num_folds: int = 5,
        seed: int = 0,
        val_sequences: list[str] | None = None,
        test_fold: int | None = None,
        augment: bool = True,
        class_weighting: str = "eq5.1",
        train_selection: str = "label",
        eval_selection: str = "proxy",
        eval_draws: int = 1,
        cache_dir: str | None = None,
        process_workers: int | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        for arg, v in (("train_selection", train_selection), ("eval_selection", eval_selection)):
            if v not in _SELECTIONS:
                raise ValueError(f"{arg}: must be one of {_SELECTIONS}, got {v!r}")
        if batch_size < 1 or num_workers < 0:
            raise ValueError(
                f"batch_size={batch_size}, num_workers={num_workers}: need batch_size >= 1, num_workers >= 0"
            )
        if builtin not in BUILTIN:
            raise ValueError(f"builtin: unknown built-in dataset {builtin!r}; choose one of {sorted(BUILTIN)}")
        # checked here, not first in setup(), so a bad value stops the CLI before anything runs;
        # a missing or malformed root too, before a run folder is made
        self.source = detect_source(root, builtin, version)
        fmt = self.source.format
        num_points = DEFAULT_NUM_POINTS[fmt] if num_points is None else num_points
        check_int(num_points, "num_points", minimum=1, owner="RadarDataModule")
        train_num_points = num_points if train_num_points is None else train_num_points
        check_int(train_num_points, "train_num_points", minimum=1, owner="RadarDataModule")
        check_real(radius, "radius", 0, low_open=True, unit="m", owner="RadarDataModule")
        if position_scale is not None:
            check_real(position_scale, "position_scale", 0, low_open=True, unit="m", owner="RadarDataModule")
            if not standardize:
                raise ValueError("RadarDataModule: position_scale scales standardised positions; set standardize=True")
        self.position_scale = None if position_scale is None else float(position_scale)
        check_real(sigma, "sigma", 0, low_open=True, unit="m", owner="RadarDataModule")
        self.nuscenes = NuScenesOptions(**nuscenes) if isinstance(nuscenes, dict) else nuscenes
        self._reader_kwargs = reader_kwargs(fmt, self.nuscenes, stride_ms)  # {} for RadarScenes
        self.mapping = get_mapping(DEFAULT_MAPPING[fmt] if mapping is None else mapping)
        check_mapping(self.source, self.mapping)
        from radar_pyg.transforms import AssembleFeatures

        self._assembler = AssembleFeatures(features, velocity=velocity)  # validates features
        self.root, self.builtin, self.version = root, builtin, self.source.version
        self.window_ms, self.stride_ms = window_ms, stride_ms
        self.odometry = check_choice(odometry, "odometry", ODOMETRY_MODES, owner="RadarDataModule")
        self.num_points, self.train_num_points = num_points, train_num_points
        self.features, self.velocity = features, velocity
        self.standardize, self.radius, self.sigma, self.gft_method = standardize, radius, sigma, gft_method
        self.batch_size, self.num_workers, self.in_memory = batch_size, num_workers, bool(in_memory)
        self.train_sampling = check_choice(train_sampling, "train_sampling", SAMPLINGS, owner="RadarDataModule")
        self.repeat_threshold = check_real(
            repeat_threshold, "repeat_threshold", 0, low_open=True, owner="RadarDataModule"
        )
        self.repeat_factors: torch.Tensor | None = None  # per training window (train_sampling="repeat_factor")
        self.val_fraction, self.fold, self.num_folds, self.seed = val_fraction, fold, num_folds, seed
        if test_fold is not None and fold is not None:
            raise ValueError(
                "RadarDataModule: give either fold (fold i is val) or test_fold (fold i is test), not both"
            )
        self.test_fold = test_fold
        if val_sequences is None and root is None and fold is None and test_fold is None and BUILTIN[builtin].val_names:
            val_sequences = BUILTIN[builtin].val_names
        if val_sequences is not None and fold is not None:
            raise ValueError("RadarDataModule: give either val_sequences or fold, not both")
        self.val_sequences = None if val_sequences is None else [str(v) for v in val_sequences]
        self.augment, self.train_selection, self.eval_selection = augment, train_selection, eval_selection
        self.eval_draws = check_int(eval_draws, "eval_draws", minimum=1, owner="RadarDataModule")
        self.cache_dir, self.process_workers = cache_dir, process_workers
        self.class_weighting = check_choice(class_weighting, "class_weighting", WEIGHTINGS, owner="RadarDataModule")
        self.splits: dict[str, list[str]] | None = None
        self.class_weights: torch.Tensor | None = None
        self.class_counts: torch.Tensor | None = None
        self.feature_mean: list[float] | None = None
        self.feature_std: list[float] | None = None
        self.dataset: RadarScenesWindows | None = None  # or its subclass NuScenesWindows
        self.subsets: dict[str, RadarScenesWindows] = {}  # split -> view with its transform (after setup)

    # ------------------------------------------------------------------ static facts
    @property
    def num_classes(self) -> int:
        return self.mapping.num_classes

    @property
    def class_names(self) -> list[str]:
        return list(self.mapping.names)

    @property
    def num_features(self) -> int:
        """Width F of ``x`` (``pos`` counts 3, any other feature 1)."""
        return len(self._assembler.feature_names)

    @property
    def static_class(self) -> int:
        """Class index of STATIC under the mapping (nuScenes: None, the points in no box), what
        ``FixedPoints(mode="label")`` drops first."""
        return static_class(self.mapping)

    # ------------------------------------------------------------------ transforms
    def pre_transform(self):
        """The cached per-window transform (:func:`radar_pyg.data.pipeline.cached_transform`)."""
        return cached_transform(self._assembler.features, self.radius, self.sigma, self.gft_method)

    def _access_transform(self, train: bool, draw: int = 0):
        """:func:`radar_pyg.data.pipeline.access_transform` of the training or the eval windows
        (eval: of draw ``draw``, :func:`radar_pyg.data.draws.draw_seed`)."""
        return access_transform(
            self.train_num_points if train else self.num_points,
            self.train_selection if train else self.eval_selection,
            self.static_class,
            self.radius,
            self.sigma,
            self.features,
            self.velocity,
            self.feature_mean,
            self.feature_std,
            seed=None if train else draw_seed(self.seed, draw),
            augment=train and self.augment,
        )

    @property
    def train_transform(self):
        return self._access_transform(train=True)

    @property
    def eval_transform(self):
        return self._access_transform(train=False)

    @property
    def eval_transforms(self) -> list:
        """The transforms of the ``eval_draws`` draws of an evaluation window (draw 0 first)."""
        return [self._access_transform(train=False, draw=d) for d in range(self.eval_draws)]

    # ------------------------------------------------------------------ Lightning hooks
    def _open(self) -> RadarScenesWindows:
        return open_windows(
            self.source,  # root None: the built-in simulated dataset, made on first use
            window_ms=self.window_ms,
            stride_ms=self.stride_ms,
            odometry=self.odometry,
            mapping=self.mapping,
            pre_transform=self.pre_transform(),
            cache_dir=self.cache_dir,
            num_workers=self.process_workers,
            **self._reader_kwargs,
        )

    def prepare_data(self) -> None:
        """Process every sequence into the cache once (later runs find it and return)."""
        self._open()

    def setup(self, stage: str | None = None) -> None:
        """Open the cache, split by sequence, compute class weights and feature statistics."""
        if self.dataset is None:
            self.dataset = self._open()
        ds = self.dataset
        categories, source = official_categories(ds), split_source(self.source, ds.raw_root)
        self.splits = split_sequences(
            categories,
            self.val_fraction,
            self.fold,
            self.num_folds,
            self.seed,
            val_sequences=self.val_sequences,
            source=source,
            test_fold=self.test_fold,
        )
        train = self.splits["train"]
        self.class_counts = ds.class_counts(train)
        if int(self.class_counts.sum()) == 0:
            raise ValueError(
                f"train split {train[:5]}... of {ds.raw_root} holds no labelled detection; check the data or the split"
            )
        self.class_weights = weights_by_name(self.class_weighting, self.class_counts)
        if self.standardize:
            names = self._assembler.features
            self.feature_mean, self.feature_std = feature_mean_std(ds.feature_moments(train), names)
            if self.position_scale is not None:
                self.feature_std = [
                    self.position_scale if name in ("pos_x", "pos_y", "pos_z") else sd
                    for name, sd in zip(names, self.feature_std)
                ]
        self.subsets = {"train": ds.subset(train, transform=self.train_transform)}  # held in memory below, when asked
        for split in ("val", "test"):
            if self.eval_draws == 1:
                self.subsets[split] = ds.subset(self.splits[split], transform=self.eval_transform)
            else:
                self.subsets[split] = EvalDraws(ds.subset(self.splits[split]), self.eval_transforms)
        if self.in_memory:
            self.subsets["train"].keep_in_memory()
        if self.train_sampling == "repeat_factor":
            view = self.subsets["train"]
            labels = (view.get(raw).y for raw in view.indices())  # untransformed: every detection
            self.repeat_factors = repeat_factors(class_presence(labels, self.num_classes), self.repeat_threshold)

    # ------------------------------------------------------------------ loaders
    def _loader(self, split: str):
        if not self.subsets:
            self.setup()
        ds = self.subsets[split]
        if len(ds) == 0 and split == "val":
            return []  # val_fraction=0: Lightning skips validation
        if len(ds) == 0:
            raise ValueError(
                f"the {split} split has no window (sequences: {self.splits[split]}); "
                f"check {split_source(self.source, self.dataset.raw_root)} or val_fraction / fold"
            )
        train = split == "train"
        factors = self.repeat_factors if train else None
        world = _distributed_rank_world()  # a module attribute, so tests can emulate a process group
        return window_loader(ds, self.batch_size, self.num_workers, train, factors, rank_world=world)

    def transfer_batch_to_device(self, batch, device: torch.device, dataloader_idx: int):
        """The batch's tensors to ``device``, its lists (``uuid``, ``sequence``) left as they are
        (:func:`radar_pyg.data.transfer.move_batch`; Lightning's default walks every uuid string)."""
        return move_batch(batch, device)

    def train_dataloader(self) -> DataLoader:
        return self._loader("train")

    def val_dataloader(self) -> DataLoader:
        return self._loader("val")

    def test_dataloader(self) -> DataLoader:
        return self._loader("test")

    def predict_dataloader(self) -> DataLoader:
        return self._loader("test")
