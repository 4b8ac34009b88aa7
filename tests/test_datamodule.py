"""RadarDataModule: splits by sequence, folds, class weights from train only, loaders."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from fixtures_datamodule import TEST, TRAIN, make_dm, small_root
from fixtures_radarscenes import write_root
from radar_pyg.data.class_weights import class_weights
from radar_pyg.data.datamodule import RadarDataModule
from radar_pyg.transforms import FEATURE_PRESETS, feature_statistics

CONTRACT = (
    "pos",
    "x",
    "y",
    "batch",
    "ptr",
    "det_index",
    "score_mask",
    "num_detections",
    "dropped_pos",
    "dropped_y",
    "dropped_det_index",
    "dropped_pos_batch",
    "edge_index",
    "edge_weight",
    "sequence",
    "window",
    "uuid",
)


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    """fixtures_datamodule.small_root; in the validation (= test) sequences the pedestrian is
    labelled CAR, so the test split has a class the train split lacks: weights computed on
    anything but train would show it."""
    return small_root(tmp_path_factory.mktemp("dm"), relabelled=TEST)


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """One processed cache for the module: windows are processed once per feature preset."""
    return tmp_path_factory.mktemp("cache")


# ---------------------------------------------------------------------- datamodule
def test_datamodule_splits_weights_and_statistics(root, cache):
    dm = make_dm(root, cache, fold=1, num_folds=5)
    s = dm.splits
    assert s["test"] == TEST and len(s["val"]) == 1 and sorted(s["train"] + s["val"]) == sorted(TRAIN)
    seen = {
        split: {dm.subsets[split][i].sequence for i in range(len(dm.subsets[split]))}
        for split in ("train", "val", "test")
    }
    assert seen == {k: set(v) for k, v in s.items()}  # windows follow their sequence
    # Class weights: Eq. 5.1 on the train split's labels only (CAR occurs only in test).
    ds = dm.dataset
    train_y = torch.cat([ds[i].y for i in ds.indices_of(s["train"])])
    counts = torch.bincount(train_y, minlength=6)
    assert counts[0] == 0 and torch.equal(dm.class_counts, counts)
    assert torch.allclose(dm.class_weights, class_weights(counts))
    assert dm.class_weights.dtype == torch.float32 and dm.class_weights.shape == (6,)
    all_y = torch.cat([ds[i].y for i in range(len(ds))])
    assert not torch.allclose(dm.class_weights, class_weights(torch.bincount(all_y, minlength=6)))
    # Standardisation statistics: the train split's cached windows, as feature_statistics gives.
    mean, std = feature_statistics([ds[i] for i in ds.indices_of(s["train"])], "thesis")
    assert dm.feature_mean == pytest.approx(mean, rel=1e-5, abs=1e-6)
    assert dm.feature_std == pytest.approx(std, rel=1e-4, abs=1e-6)
    assert dm.num_classes == 6 and dm.class_names[5] == "STATIC" and dm.num_features == 8


def test_setup_is_cheap_after_prepare(root, cache):
    make_dm(root, cache)
    dm = RadarDataModule(root=str(root), cache_dir=str(cache), num_points=120, process_workers=0)
    dm.setup("fit")
    assert dm.dataset.processed_sequences == []


@pytest.mark.parametrize("preset", sorted(FEATURE_PRESETS))
def test_batches_have_the_contract(root, cache, preset):
    dm = make_dm(root, cache, features=preset)
    assert dm.num_features == len(FEATURE_PRESETS[preset])
    for name, loader in (
        ("train", dm.train_dataloader()),
        ("val", dm.val_dataloader()),
        ("test", dm.test_dataloader()),
        ("predict", dm.predict_dataloader()),
    ):
        batch = next(iter(loader))
        for key in CONTRACT:
            assert key in batch, (name, key)
        assert batch.num_graphs == 2 and batch.pos.shape == (240, 3), name
        assert batch.x.shape == (240, dm.num_features) and batch.x.dtype == torch.float32, name
        assert bool(torch.isfinite(batch.x).all()), name
        assert batch.edge_index.max() < 240 and batch.y.shape == (240,), name
        assert int(batch.dropped_pos.size(0)) == int(batch.num_detections.sum()) - int(batch.score_mask.sum())


def test_train_is_augmented_and_eval_is_deterministic(root, cache):
    dm = make_dm(root, cache)
    first, again = (next(iter(dm.val_dataloader())) for _ in range(2))
    assert torch.equal(first.x, again.x) and torch.equal(first.det_index, again.det_index)
    t1, t2 = dm.subsets["train"][0], dm.subsets["train"][0]
    assert not torch.equal(t1.x, t2.x)  # noise + scale (and a random selection) each access
    # The evaluation selection is label-free: scrambling y changes nothing it keeps or drops.
    window = dm.dataset[dm.dataset.indices_of(TEST)[0]]
    scrambled = window.clone()
    scrambled.y = torch.full_like(window.y, 5)
    a, b = dm.eval_transform(window), dm.eval_transform(scrambled)
    assert torch.equal(a.det_index, b.det_index) and torch.equal(a.dropped_det_index, b.dropped_det_index)
    assert a.dropped_det_index.numel() > 0
    plain = make_dm(root, cache, augment=False, train_selection="proxy")
    assert "RadarAugmentation" not in repr(plain.train_transform)
    assert "mode='label'" in repr(dm.train_transform) and "mode='proxy'" in repr(dm.eval_transform)


def test_in_memory_training_windows_are_read_once_and_batches_stay_the_same(root, cache, monkeypatch):
    from radar_pyg.data import dataset as dataset_module

    reads = []
    load = dataset_module.load_window
    monkeypatch.setattr(dataset_module, "load_window", lambda path: reads.append(path) or load(path))

    def two_epochs(dm):
        torch.manual_seed(0)
        return [b for _ in range(2) for b in dm.train_dataloader()]

    files, memory = (two_epochs(make_dm(root, cache, in_memory=flag)) for flag in (False, True))
    n_train = len(make_dm(root, cache).subsets["train"])
    assert len(reads) == 2 * n_train + n_train  # from files: every epoch; in memory: once
    assert len(files) == len(memory) > 0
    for a, b in zip(files, memory):  # the same random augmentation and selection, bit for bit
        assert a.keys() == b.keys()
        for key in ("x", "pos", "y", "det_index", "edge_index", "edge_weight", "dropped_pos"):
            assert torch.equal(a[key], b[key]), key
        assert a.uuid == b.uuid
    dm = make_dm(root, cache, in_memory=True)
    train = dm.subsets["train"]
    for _ in range(2):
        train[0]  # transforms set attributes on what they get: the held window keeps its own
    raw = train.indices()[0]
    held, fresh = train._memory[raw], load(train.window_path(raw))
    assert held.keys() == fresh.keys() and all(
        torch.equal(held[k], fresh[k]) if torch.is_tensor(held[k]) else held[k] == fresh[k] for k in fresh.keys()
    )
    assert dm.subsets["val"]._memory is None and dm.subsets["test"]._memory is None


def test_train_num_points_sets_only_the_training_windows(root, cache):
    dm = make_dm(root, cache, num_points=120, train_num_points=64)
    train = next(iter(dm.train_dataloader()))
    assert train.pos.shape == (2 * 64, 3) and train.x.shape == (2 * 64, dm.num_features)
    assert int(train.dropped_pos.size(0)) == int(train.num_detections.sum()) - int(train.score_mask.sum())
    for loader in (dm.val_dataloader(), dm.test_dataloader()):
        assert next(iter(loader)).pos.shape == (2 * 120, 3)
    assert make_dm(root, cache, num_points=120).train_num_points == 120  # None: num_points
    with pytest.raises(ValueError, match="train_num_points"):
        RadarDataModule(root=str(root), train_num_points=0)


def test_position_scale_divides_the_position_columns_by_one_length(root, cache):
    plain = make_dm(root, cache)
    dm = make_dm(root, cache, position_scale=2.0)
    assert dm.feature_mean == plain.feature_mean  # the means are still subtracted
    assert dm.feature_std[:3] == [2.0, 2.0, 2.0] and dm.feature_std[3:] == plain.feature_std[3:]
    window = dm.subsets["test"][0]
    mean = torch.tensor(plain.feature_mean[:3])
    assert torch.allclose(window.x[:, :3], (window.pos - mean) / 2.0, atol=1e-5)
    assert torch.allclose(window.x[:, 3:], plain.subsets["test"][0].x[:, 3:])
    with pytest.raises(ValueError, match="position_scale"):
        RadarDataModule(root=str(root), position_scale=0.0)
    with pytest.raises(ValueError, match="position_scale.*standardize=True"):
        RadarDataModule(root=str(root), position_scale=2.0, standardize=False)


@pytest.mark.parametrize("num_points", [120, 400])  # below (drop) and above (repeat) M
def test_every_test_detection_is_scored_exactly_once(root, cache, num_points):
    dm = make_dm(root, cache, num_points=num_points)
    windows = 0
    for batch in dm.test_dataloader():
        for g in range(batch.num_graphs):
            kept = batch.det_index[(batch.batch == g) & batch.score_mask]
            dropped = batch.dropped_det_index[batch.dropped_pos_batch == g]
            covered = torch.sort(torch.cat([kept, dropped])).values
            assert torch.equal(covered, torch.arange(int(batch.num_detections[g]))), (batch.sequence[g], g)
            windows += 1
    assert windows == sum(dm.dataset.window_counts[n] for n in TEST) == 6


def test_bad_arguments(root, tmp_path):
    with pytest.raises(ValueError, match="eval_selection"):
        RadarDataModule(root=str(root), eval_selection="labels")
    with pytest.raises(ValueError, match="unknown preset"):
        RadarDataModule(root=str(root), features="fancy")
    with pytest.raises(ValueError, match="nowhere.*dataset root not found"):  # at construction, not in setup
        RadarDataModule(root=str(tmp_path / "nowhere"), cache_dir=str(tmp_path))


def test_no_root_uses_the_builtin_simulated_data(tmp_path, monkeypatch):
    monkeypatch.setenv("RADAR_PYG_CACHE", str(tmp_path))
    dm = RadarDataModule(
        builtin="sim-tiny", features="raw", num_points=256, batch_size=2, num_workers=0, process_workers=0
    )
    dm.prepare_data()
    dm.setup("test")
    assert dm.dataset.raw_root.parent == tmp_path and dm.dataset.raw_root.name.startswith("sim-tiny-")
    assert dm.dataset.cache_path.parent == tmp_path / "processed"
    cats = {n: dm.dataset.radarscenes.category(n) for n in dm.dataset.sequence_names}
    assert dm.splits["test"] == [n for n, c in cats.items() if c == "validation"] != []
    batch = next(iter(dm.test_dataloader()))
    assert batch.x.shape == (2 * 256, 5)
    assert dm.val_sequences is None  # sim-tiny has no validation drives: val_fraction splits


def test_named_val_sequences_reach_the_datamodule(root, cache):
    train = [n for n in make_dm(root, cache).splits["train"]]
    dm = make_dm(root, cache, val_sequences=[train[0]])
    assert dm.splits["val"] == [train[0]] and train[0] not in dm.splits["train"]
    assert len(dm.subsets["val"]) > 0


def test_window_ms_and_stride_ms_reach_the_dataset(root, cache):
    dm = make_dm(root, cache, features="raw", window_ms=250.0)
    assert dm.dataset.window_ms == 250.0 and dm.dataset.stride_ms is None
    assert sum(dm.dataset.window_counts.values()) == 7 * 5  # 1.2 s in windows of 250 ms
    overlapping = make_dm(root, cache, features="raw", window_ms=500.0, stride_ms=250.0)
    assert overlapping.dataset.stride_ms == 250.0 and sum(overlapping.dataset.window_counts.values()) == 7 * 5


# ---------------------------------------------------------------------- builtin
def test_builtin_is_checked_documented_and_settable_from_yaml():
    import yaml
    from lightning import LightningDataModule
    from lightning.pytorch.cli import LightningArgumentParser

    from radar_pyg.data import BUILTIN

    assert "builtin" in RadarDataModule.__doc__ and all(name in RadarDataModule.__doc__ for name in BUILTIN)
    with pytest.raises(ValueError, match=r"builtin: unknown built-in dataset 'sim-huge'; choose one of"):
        RadarDataModule(builtin="sim-huge")
    parser = LightningArgumentParser(exit_on_error=False)
    parser.add_subclass_arguments(LightningDataModule, "data")
    config = {
        "data": {
            "class_path": "radar_pyg.data.RadarDataModule",
            "init_args": {"builtin": "sim-tiny", "num_points": 64, "num_workers": 0},
        }
    }
    instantiate = getattr(parser, "instantiate", None) or parser.instantiate_classes  # jsonargparse < 4.49
    dm = instantiate(parser.parse_string(yaml.safe_dump(config))).data
    assert isinstance(dm, RadarDataModule) and dm.builtin == "sim-tiny" and dm.root is None


def test_odometry_mode_reaches_the_windows_and_their_cache(root, cache):
    interp, index = make_dm(root, cache), make_dm(root, cache, odometry="index")
    interp.setup("fit"), index.setup("fit")
    assert (interp.dataset.odometry, index.dataset.odometry) == ("interpolate", "index")
    assert interp.dataset.cache_path != index.dataset.cache_path
    with pytest.raises(ValueError, match="RadarDataModule: odometry must be one of 'interpolate', 'index'"):
        make_dm(root, cache, odometry="nearest")


def test_repeat_factor_sampling_draws_windows_of_rare_classes_more_often(tmp_path):
    from torch.utils.data import WeightedRandomSampler

    from radar_pyg.data.sampling import class_presence, repeat_factors

    categories = {"sequence_1": "train", "sequence_2": "train", "sequence_3": "train", "sequence_4": "validation"}
    rare = write_root(tmp_path / "radarscenes", categories, ["sequence_1"])  # CAR in 3 of the 9 train windows
    uniform = make_dm(rare, tmp_path / "cache", val_fraction=0.0)
    assert uniform.repeat_factors is None and not isinstance(uniform.train_dataloader().sampler, WeightedRandomSampler)
    dm = make_dm(rare, tmp_path / "cache", val_fraction=0.0, train_sampling="repeat_factor", repeat_threshold=0.75)
    train = dm.subsets["train"]
    presence = class_presence([train.get(raw).y for raw in train.indices()], dm.num_classes)
    car = dm.class_names.index("CAR")
    assert int(presence[:, car].sum()) == 3 and len(train) == 9
    # r = sqrt(0.75 / (3 / 9)) = 1.5 for the CAR windows; the pedestrian (6 of 9) sqrt(1.125) > 1 too
    assert torch.allclose(dm.repeat_factors[presence[:, car]], torch.tensor(1.5))
    assert torch.allclose(dm.repeat_factors[~presence[:, car]], torch.tensor(1.125).sqrt())
    assert torch.equal(dm.repeat_factors, repeat_factors(presence, 0.75))
    sampler = dm.train_dataloader().sampler
    assert isinstance(sampler, WeightedRandomSampler) and sampler.num_samples == len(train) and sampler.replacement
    assert torch.equal(sampler.weights, dm.repeat_factors.double())
    with pytest.raises(ValueError, match="train_sampling"):
        RadarDataModule(root=str(rare), train_sampling="balanced")


def test_spread_feature_is_cached_on_the_full_window_and_assembled(root, cache):
    from radar_pyg.transforms import NeighbourhoodSpread, RadiusGraph

    dm = make_dm(root, cache, features=["pos_x", "pos_y", "rcs", "v", "deg", "spread"], standardize=False)
    assert "NeighbourhoodSpread" in repr(dm.pre_transform())
    window = dm.dataset[dm.dataset.indices_of(TEST)[0]]
    direct = NeighbourhoodSpread()(RadiusGraph(r=dm.radius, sigma=dm.sigma)(window.clone()))
    assert torch.equal(window.spread, direct.spread) and bool((window.spread > 0).any())
    x = dm.eval_transform(window)
    kept = x.det_index[x.score_mask]
    assert torch.equal(x.x[x.score_mask, 5], window.spread[kept].float())


def test_batch_transfer_moves_every_tensor_as_lightnings_default_and_leaves_lists(root, cache):
    from lightning.fabric.utilities.apply_func import move_data_to_device

    from radar_pyg.data.transfer import move_batch

    dm = make_dm(root, cache, features="raw")
    for device in (torch.device("cpu"), torch.device("meta")):
        torch.manual_seed(0)
        batch = next(iter(dm.train_dataloader()))
        detections = batch.num_detections.tolist()
        ours = dm.transfer_batch_to_device(batch, device, 0)
        torch.manual_seed(0)
        default = move_data_to_device(next(iter(dm.train_dataloader())), device)
        assert sorted(ours.keys()) == sorted(default.keys())
        for key in default.keys():
            a, b = ours[key], default[key]
            if isinstance(b, torch.Tensor):
                assert a.device == b.device == device, key
                assert a.dtype == b.dtype and a.shape == b.shape, key
                if device.type == "cpu":
                    assert torch.equal(a, b), key
            else:
                assert a == b, key
        assert [len(u) for u in ours.uuid] == detections  # one uuid per original detection, untouched
    # not a PyG batch: Lightning's own function
    moved = move_batch({"x": torch.ones(2), "names": ["a"]}, "meta")
    assert moved["x"].device == torch.device("meta") and moved["names"] == ["a"]
