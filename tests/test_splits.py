"""Splits by sequence (radar_pyg.data.splits): the official test split and a seeded or named
val; folds of the train sequences; the built-in data's validation and extra training drives;
cross-validation by sequence (thesis Sec. 5.7.4.1): each fold of all sequences is the test
fold once, val comes from the other folds (``split_sequences(test_fold=...)``, RadarDataModule)."""

from __future__ import annotations

import json
from itertools import combinations

import pytest

from radar_pyg.data.datamodule import RadarDataModule, split_sequences

CATS = {**{f"s{i}": "train" for i in range(10)}, "v1": "validation", "v2": "validation"}
ALL = set(CATS)


def test_split_by_sequence_official_test_and_seeded_val():
    split = split_sequences(CATS, val_fraction=0.3, seed=0)
    assert split["test"] == ["v1", "v2"]
    assert len(split["val"]) == 3 and len(split["train"]) == 7
    for a, b in combinations(("train", "val", "test"), 2):
        assert not set(split[a]) & set(split[b]), (a, b)
    assert set(split["train"]) | set(split["val"]) == {f"s{i}" for i in range(10)}
    assert split_sequences(CATS, val_fraction=0.3, seed=0) == split  # deterministic
    others = {tuple(split_sequences(CATS, val_fraction=0.3, seed=s)["val"]) for s in range(1, 6)}
    assert len(others | {tuple(split["val"])}) > 1  # the seed chooses
    assert split_sequences(CATS, val_fraction=0.0)["val"] == []
    assert len(split_sequences({"a": "train", "b": "train"}, val_fraction=0.01)["val"]) == 1


def test_folds_partition_the_train_sequences():
    folds = [split_sequences(CATS, fold=i, num_folds=4, seed=3) for i in range(4)]
    vals = [set(f["val"]) for f in folds]
    assert set().union(*vals) == {f"s{i}" for i in range(10)}
    assert sum(len(v) for v in vals) == 10 and all(len(v) in (2, 3) for v in vals)
    for f, v in zip(folds, vals):
        assert set(f["train"]) == {f"s{i}" for i in range(10)} - v
        assert f["test"] == ["v1", "v2"]
    assert [split_sequences(CATS, fold=i, num_folds=4, seed=3) for i in range(4)] == folds


def test_named_val_sequences_are_the_val_split():
    split = split_sequences(CATS, val_fraction=0.3, seed=0, val_sequences=["s7", "s2", "s7"])
    assert split["val"] == ["s2", "s7"] and split["test"] == ["v1", "v2"]
    assert split["train"] == [f"s{i}" for i in range(10) if i not in (2, 7)]
    with pytest.raises(ValueError, match="val_sequences: 'v1' is not a 'train' sequence"):
        split_sequences(CATS, val_sequences=["v1"])
    with pytest.raises(ValueError, match="val_sequences: 'nope'"):
        split_sequences(CATS, val_sequences=["s1", "nope"])
    with pytest.raises(ValueError, match="leave at least one"):
        split_sequences(CATS, val_sequences=[f"s{i}" for i in range(10)])
    with pytest.raises(ValueError, match="either val_sequences or fold"):
        split_sequences(CATS, fold=0, val_sequences=["s1"])


def test_builtin_validation_drives_extend_the_dataset_without_changing_it():
    from radar_pyg.data.builtin import BUILTIN, SimSpec, spec_key
    from radar_pyg.sim.dataset import split_categories

    spec = BUILTIN["sim-default"]
    assert spec.val_names == ["sequence_17", "sequence_18", "sequence_19", "sequence_20"]
    # the 16 drives keep their categories (12 train, 4 test), the 4 validation drives are "train"
    assert spec.categories == split_categories(16, 0.25) + ["train"] * 4
    # a spec without validation drives keeps the key it had before the field existed
    assert spec_key(SimSpec(16, 30.0, 0)) != spec_key(SimSpec(16, 30.0, 0, val_sequences=4))
    assert SimSpec(16, 30.0, 0).val_names == [] and BUILTIN["sim-tiny"].val_names == []
    dm = RadarDataModule(num_workers=0)  # the built-in default: validation drives, nothing simulated yet
    assert dm.val_sequences == spec.val_names
    assert RadarDataModule(num_workers=0, fold=1).val_sequences is None  # folds cut the train drives
    assert RadarDataModule(num_workers=0, val_sequences=["sequence_1"]).val_sequences == ["sequence_1"]
    with pytest.raises(ValueError, match="either val_sequences or fold"):
        RadarDataModule(num_workers=0, fold=1, val_sequences=["sequence_1"])


def test_extra_training_drives_extend_the_dataset_without_changing_it(tmp_path, monkeypatch):
    """sim-default-4x (-8x) is sim-default's 20 drives byte for byte plus 36 (84) training drives; the
    validation drives and the test split stay the same, and sim-default keeps its cache key."""
    from radar_pyg.data.builtin import BUILTIN, SimSpec, builtin_root, spec_key

    base, big, bigger = BUILTIN["sim-default"], BUILTIN["sim-default-4x"], BUILTIN["sim-default-8x"]
    assert big.total == 56 and big.categories == base.categories + ["train"] * 36
    assert bigger.total == 104 and bigger.categories == big.categories + ["train"] * 48
    assert big.val_names == base.val_names == bigger.val_names and spec_key(big) != spec_key(base)
    assert len({spec_key(base), spec_key(big), spec_key(bigger)}) == 3
    assert spec_key(SimSpec(16, 30.0, 0, val_sequences=4, extra_train_sequences=0)) == spec_key(base)
    small, more = SimSpec(2, 1.0, 0, val_sequences=1), SimSpec(2, 1.0, 0, val_sequences=1, extra_train_sequences=1)
    monkeypatch.setitem(BUILTIN, "_t_small", small)
    monkeypatch.setitem(BUILTIN, "_t_more", more)
    a, b = builtin_root("_t_small", tmp_path, progress=False), builtin_root("_t_more", tmp_path, progress=False)
    for name in ("sequence_1", "sequence_2", "sequence_3"):
        assert (a / "data" / name / "radar_data.h5").read_bytes() == (b / "data" / name / "radar_data.h5").read_bytes()
    assert not (a / "data" / "sequence_4").exists() and (b / "data" / "sequence_4" / "radar_data.h5").is_file()
    cats = json.loads((b / "data" / "sequences.json").read_text())["sequences"]
    assert (
        [cats[f"sequence_{i}"]["category"] for i in range(1, 5)]
        == more.categories
        == ["train", "validation", "train", "train"]
    )


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(fold=4, num_folds=4), "fold"),
        (dict(fold=0, num_folds=11), "num_folds"),
        (dict(val_fraction=1.0), "val_fraction"),
    ],
)
def test_split_arguments_are_checked(kw, match):
    with pytest.raises(ValueError, match=match):
        split_sequences(CATS, **kw)
    with pytest.raises(ValueError, match="category 'test'"):
        split_sequences({"a": "train", "b": "test"})


# ---------------------------------------------------------------------- cross-validation by sequence
@pytest.mark.parametrize("k", [2, 3, 5, 12])
def test_the_k_test_folds_partition_all_sequences(k):
    folds = [split_sequences(CATS, test_fold=i, num_folds=k, seed=3, val_fraction=0.2) for i in range(k)]
    tests = [set(f["test"]) for f in folds]
    assert set().union(*tests) == ALL and sum(len(t) for t in tests) == len(ALL)  # a partition
    sizes = [len(t) for t in tests]
    assert max(sizes) - min(sizes) <= 1  # near-equal folds of sequences
    for f in folds:
        for a, b in combinations(("train", "val", "test"), 2):
            assert not set(f[a]) & set(f[b]), (a, b)
        assert set(f["train"]) | set(f["val"]) | set(f["test"]) == ALL
        assert f["train"] and (f["val"] or k == 12)
    # deterministic, and the seed chooses
    assert [split_sequences(CATS, test_fold=i, num_folds=k, seed=3, val_fraction=0.2) for i in range(k)] == folds
    if k < 12:
        other = [set(split_sequences(CATS, test_fold=i, num_folds=k, seed=4)["test"]) for i in range(k)]
        assert other != tests


def test_val_is_a_share_of_the_other_folds_or_the_named_sequences():
    f = split_sequences(CATS, test_fold=0, num_folds=4, seed=0, val_fraction=0.25)
    rest = ALL - set(f["test"])
    assert len(f["val"]) == round(0.25 * len(rest)) and set(f["val"]) < rest
    assert split_sequences(CATS, test_fold=0, num_folds=4, seed=0, val_fraction=0.0)["val"] == []
    named = sorted(rest)[:2]
    g = split_sequences(CATS, test_fold=0, num_folds=4, seed=0, val_sequences=named)
    assert g["val"] == sorted(named) and set(g["train"]) == rest - set(named)
    with pytest.raises(ValueError, match="is not outside test fold 0"):
        split_sequences(CATS, test_fold=0, num_folds=4, seed=0, val_sequences=[f["test"][0]])


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(test_fold=0, num_folds=13), r"num_folds: must be an int in 2\.\.12"),
        (dict(test_fold=5, num_folds=5), r"test_fold: must be an int in 0\.\.4"),
        (dict(test_fold=0, num_folds=5, fold=1), "either fold"),
        (dict(test_fold=0, num_folds=12, val_fraction=0.1), None),  # 11 left: fine
    ],
)
def test_cross_validation_arguments_are_checked(kw, match):
    if match is None:
        assert len(split_sequences(CATS, **kw)["test"]) == 1
        return
    with pytest.raises(ValueError, match=match):
        split_sequences(CATS, **kw)


def test_too_few_sequences_outside_the_test_fold_is_an_error():
    with pytest.raises(ValueError, match="leave 1 sequence"):
        split_sequences({"a": "train", "b": "validation"}, test_fold=0, num_folds=2)


def test_datamodule_takes_test_fold_and_drops_the_builtin_val_default():
    dm = RadarDataModule(num_workers=0, test_fold=1, num_folds=5)  # nothing simulated yet
    assert dm.test_fold == 1 and dm.val_sequences is None
    with pytest.raises(ValueError, match="either fold"):
        RadarDataModule(num_workers=0, fold=0, test_fold=1)
