"""benchmarks/bigger_test_split.py: a root of a source's training drives and new test drives."""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import pytest

from radar_pyg.data.splits import split_sequences
from radar_pyg.sim import simulate_radarscenes

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
bigger = importlib.import_module("bigger_test_split")


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    root = tmp_path_factory.mktemp("source")
    return simulate_radarscenes(root, 3, 2.0, 0, categories=["train", "validation", "train"], progress=False)


def read_index(root: Path) -> dict:
    return json.loads((root / "data" / "sequences.json").read_text())["sequences"]


def test_training_drives_linked_and_new_test_drives_renamed(source, tmp_path):
    out = tmp_path / "bigger"
    assert bigger.build(Path(source), out, 2, 2.0, 7) == ["sequence_101", "sequence_102"]
    index = read_index(out)
    assert index == {
        "sequence_1": {"category": "train"},
        "sequence_3": {"category": "train"},
        "sequence_101": {"category": "validation"},
        "sequence_102": {"category": "validation"},
    }  # the source's own test drive (sequence_2) is left out
    for name in ("sequence_1", "sequence_3"):
        link = out / "data" / name
        assert link.is_symlink() and link.resolve() == (Path(source) / "data" / name).resolve()
    oracle = simulate_radarscenes(tmp_path / "oracle", 2, 2.0, 7, progress=False)  # the same draws, unrenamed
    for i, name in enumerate(("sequence_101", "sequence_102"), start=1):
        ref = Path(oracle) / "data" / f"sequence_{i}"
        assert (out / "data" / name / "radar_data.h5").read_bytes() == (ref / "radar_data.h5").read_bytes()
        meta, ref_meta = (json.loads((d / "scenes.json").read_text()) for d in (out / "data" / name, ref))
        assert meta["sequence_name"] == name and meta["scenes"] == ref_meta["scenes"]
    assert not any(p.name != "data" for p in out.iterdir())  # no simulation folder left
    split = split_sequences({name: entry["category"] for name, entry in index.items()}, val_sequences=["sequence_3"])
    assert split == {"train": ["sequence_1"], "val": ["sequence_3"], "test": ["sequence_101", "sequence_102"]}


def test_the_default_offset_clears_every_source_name():
    assert bigger.default_offset(["sequence_1", "sequence_20", "other"]) == 100
    assert bigger.default_offset(["sequence_56", "sequence_99"]) == 100
    assert bigger.default_offset(["sequence_100", "sequence_104"]) == 200  # sim-default-8x's 104 drives


def test_bad_input_is_one_line_and_writes_nothing(source, tmp_path, monkeypatch, capsys):
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("mine")
    with pytest.raises(ValueError, match="is not empty"):
        bigger.build(Path(source), full, 1, 2.0, 7)
    assert [p.name for p in full.iterdir()] == ["keep.txt"]
    with pytest.raises(ValueError, match="give a larger --offset"):
        bigger.build(Path(source), tmp_path / "clash", 1, 2.0, 7, offset=0)  # sequence_1 is the source's

    def fail(*args, **kwargs):
        raise RuntimeError("simulation interrupted")

    monkeypatch.setattr(bigger, "simulate_radarscenes", fail)
    with pytest.raises(RuntimeError):
        bigger.build(Path(source), tmp_path / "never", 1, 2.0, 7)
    assert not (tmp_path / "never").exists() and list(tmp_path.glob("never*")) == []
    for argv, message in (
        (["--builtin", "sim-nuscenes-default"], "is not a built-in RadarScenes dataset"),
        (["--sequences", "0"], "must be >= 1"),
        (["--seed", "0"], "sim-default's own seed"),
    ):
        assert bigger.main(argv + ["--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_the_command_on_a_built_in_dataset(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RADAR_PYG_CACHE", str(tmp_path / "cache"))  # sim-tiny is made there
    out = tmp_path / "tiny-bigger"
    assert bigger.main(["--builtin", "sim-tiny", "--out", str(out), "--sequences", "1", "--duration", "1"]) == 0
    printed = capsys.readouterr().out
    index = read_index(out)
    assert [name for name, entry in index.items() if entry["category"] == "validation"] == ["sequence_101"]
    assert all((out / "data" / name).is_symlink() for name, entry in index.items() if entry["category"] == "train")
    # sim-tiny has no validation drives (a val_fraction share): the printed commands name none
    assert f"--data.init_args.root {out}\n" in printed and "val_sequences" not in printed
    assert f"difficulty.py --root {out} --static-threshold\n" in printed
