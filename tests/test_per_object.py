"""benchmarks/per_object.py (recall per fine label and per object) and the predictions.csv files
of benchmarks/difficulty.py --predictions, on a small simulated root."""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from sklearn.metrics import f1_score

from radar_pyg.io.radarscenes import RadarScenesRoot, iter_windows
from radar_pyg.reports import read_predictions_csv, write_predictions_csv

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
difficulty = importlib.import_module("difficulty")
per_object = importlib.import_module("per_object")


@pytest.fixture(scope="module")
def root(simulated_dataset):
    return simulated_dataset(4, 3.0, 0)


def _write(path: Path, truth: dict, pred: np.ndarray, rows=None, true=None) -> str:
    rows = np.arange(truth["uuid"].size) if rows is None else rows
    cols = {
        "sequence": ["s"] * rows.size,
        "window": np.zeros(rows.size, dtype=int),
        "uuid": truth["uuid"][rows],
        "true": (truth["y"] if true is None else true)[rows],
        "pred": pred[rows],
    }
    write_predictions_csv(path, cols, per_object.NAMES)
    return str(path)


def _table(text: str, first: str) -> dict[str, list[str]]:
    """Rows of the Markdown table whose header starts with ``| first``, by first cell."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first}"))
    out = {}
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        out.setdefault(cells[0], []).append(cells[1:])
    return out


def test_report_against_counts_made_here(root, tmp_path, capsys):
    truth = per_object.load_truth(root)
    # brute force over the windows: the tracked non-static objects of each drive, per fine label
    objects, fine_objects, speeds = {}, {}, {}
    for name in RadarScenesRoot(root).sequences("validation"):
        for w in iter_windows(root, name, window_ms=500):
            f = w.fields
            for track, cls, fine, vr in zip(f["track_id"], f["class_id"], f["label_id"], f["vr_compensated"]):
                if track and cls != per_object.STATIC:
                    objects.setdefault(int(cls), set()).add((name, track))
                    fine_objects.setdefault(int(fine), set()).add((name, track))
                    speeds.setdefault(f"{name}/{track}", []).append(abs(float(vr)))
    assert len(objects) >= 2  # at least two road-user classes with tracks
    y = truth["y"]
    rng = np.random.default_rng(0)
    shuffled = rng.permutation(y.size)  # the join is by uuid, not by row order
    perfect = _write(tmp_path / "perfect.csv", truth, y, rows=shuffled)
    all_car = _write(tmp_path / "car.csv", truth, np.zeros_like(y))
    assert per_object.main(["--root", str(root), f"oracle={perfect}", f"car={all_car}", "--objects", "CAR"]) == 0
    text = capsys.readouterr().out
    fine = _table(text, "fine label")
    for lab, objs in fine_objects.items():
        row = fine[per_object.RadarScenesLabel(lab).name][0]
        s = (truth["fine"] == lab) & (y != per_object.STATIC)
        assert int(row[0]) == len(objs) and int(row[1]) == int(s.sum())
        assert row[2] == "1.00"
        assert row[3] == ("1.00" if lab == 0 else "0.00")  # CAR is fine label 0
    go = _table(text, "true class")
    assert go["CAR"][1][1:] == ["1.00", "0.00", "0.00", "0.00", "0.00", "0.00"]  # "car": every car detection a car
    per_class = _table(text, "class")
    for cls, objs in objects.items():
        row = per_class[per_object.NAMES[cls]][0]
        assert int(row[0]) == len(objs)
        assert row[1:] == (["1.00", "1.00", "0.00", "0.00"] if cls == 0 else ["1.00", "0.00", "0.00", "1.00"])
    cars = _table(text, "CAR object")
    assert len(cars) == len(objects[0]) and all(r[0][4:] == ["1.00", "1.00"] for r in cars.values())
    for key, rows in cars.items():  # detections and mean |v_r| of each car, against the loop above
        assert int(rows[0][1]) == len(speeds[key]) and rows[0][2] == f"{np.mean(speeds[key]):.1f}"


def test_split_listing_without_predictions(root, capsys):
    train = RadarScenesRoot(root).sequences("train")
    assert len(train) >= 2
    val = train[:1]
    for split, names in (("train", train[1:]), ("val", val)):
        objects = {}  # brute force: the tracked non-static objects of these drives and their detections
        for name in names:
            for w in iter_windows(root, name, window_ms=500):
                f = w.fields
                for track, cls in zip(f["track_id"], f["class_id"]):
                    if track and cls != per_object.STATIC:
                        objects.setdefault(int(cls), {}).setdefault(f"{name}/{track}", 0)
                        objects[int(cls)][f"{name}/{track}"] += 1
        cls = max(objects, key=lambda c: len(objects[c]))
        name = per_object.NAMES[cls]
        argv = ["--root", str(root), "--split", split, "--val-sequences", ",".join(val), "--objects", name]
        assert per_object.main(argv) == 0
        text = capsys.readouterr().out
        assert "true class" not in text  # no method, no confusion table
        assert {k: int(r[0][0]) for k, r in _table(text, "class").items()} == {
            per_object.NAMES[c]: len(o) for c, o in objects.items()
        }
        rows = _table(text, f"{name} object")
        assert {k: int(r[0][1]) for k, r in rows.items()} == objects[cls]


def test_seeds_of_one_method_are_mean_min_max(root, tmp_path, capsys):
    truth = per_object.load_truth(root)
    y = truth["y"]
    half = np.where(np.arange(y.size) % 2 == 0, y, per_object.STATIC)
    a, b = _write(tmp_path / "a.csv", truth, y), _write(tmp_path / "b.csv", truth, half)
    assert per_object.main(["--root", str(root), f"m={a}", f"m={b}"]) == 0
    text = capsys.readouterr().out
    assert "| m (2) |" in text
    s = (truth["fine"] == 0) & (y == 0)
    second = (half[s] == y[s]).mean()
    row = _table(text, "fine label")["CAR"][0]
    assert row[2] == f"{(1 + second) / 2:.2f} [{second:.2f}, 1.00]"


def test_speed_bins_against_a_loop(root, tmp_path, capsys):
    truth = per_object.load_truth(root)
    y = truth["y"]
    rng = np.random.default_rng(1)
    noisy = np.where(rng.random(y.size) < 0.3, rng.integers(0, len(per_object.NAMES), y.size), y)
    a = _write(tmp_path / "a.csv", truth, noisy)
    assert per_object.main(["--root", str(root), f"m={a}", "--speed-bins", "0.2,1"]) == 0
    rows = _table(capsys.readouterr().out, "true class | abs")
    # brute force over the windows: per class and bin of |vr_compensated|, detections, hits, calls STATIC
    pred = dict(zip(truth["uuid"], noisy))
    counts = {}
    for name in RadarScenesRoot(root).sequences("validation"):
        for w in iter_windows(root, name, window_ms=500):
            f = w.fields
            for u, cls, vr in zip(f["uuid"], f["class_id"], f["vr_compensated"]):
                v = abs(float(vr))
                key = (per_object.NAMES[cls], "0-0.2" if v < 0.2 else "0.2-1" if v < 1 else "1-inf")
                c = counts.setdefault(key, [0, 0, 0])
                c[0] += 1
                c[1] += int(pred[str(u)] == cls)
                c[2] += int(pred[str(u)] == per_object.STATIC)
    got = {(k, r[0]): r[1:] for k, rs in rows.items() for r in rs}
    assert set(got) == set(counts) and len(counts) >= 6
    for key, (n, hit, static) in counts.items():
        assert got[key] == [str(n), f"{hit / n:.2f}", f"{static / n:.2f}"], key


def test_difficulty_predictions_are_its_scores(root, tmp_path, capsys):
    out, js = tmp_path / "pred", tmp_path / "res.json"
    args = ["--root", str(root), "--static-threshold", "--predictions", str(out), "--json", str(js)]
    assert difficulty.main(args) == 0
    res = json.loads(js.read_text())
    truth = per_object.load_truth(root)
    for key in ("point", "neighbourhood"):
        p = read_predictions_csv(out / f"{key}.csv")
        assert p["uuid"].size == truth["uuid"].size == res["n_validation"]
        assert sorted(out.iterdir()) == [out / "neighbourhood.csv", out / "point.csv"]  # no temp file left
        chosen = res[key]["static_operating_point"]["chosen"]["f1_macro"]
        labels = list(range(len(per_object.NAMES)))
        f1 = f1_score(p["true_id"], p["pred_id"], average="macro", labels=labels, zero_division=0)
        assert f1 == pytest.approx(chosen)
    capsys.readouterr()
    assert per_object.main(["--root", str(root), f"b={out / 'neighbourhood.csv'}", f"a={out / 'point.csv'}"]) == 0
    assert "| b (1) | a (1) |" in capsys.readouterr().out


def test_one_line_errors(root, tmp_path, capsys):
    truth = per_object.load_truth(root)
    y, n = truth["y"], truth["uuid"].size
    wrong_true = y.copy()
    wrong_true[0] = (y[0] + 1) % len(per_object.NAMES)
    other = dict(truth, uuid=truth["uuid"].copy())
    other["uuid"][3] = "not-a-detection"
    cases = {
        "each detection must be there once": _write(tmp_path / "short.csv", truth, y, rows=np.arange(n - 1)),
        "distinct of": _write(tmp_path / "dup.csv", truth, y, rows=np.r_[np.arange(n - 1), 0]),
        "not in the root's test split": _write(tmp_path / "other.csv", other, y),
        "true_id differs": _write(tmp_path / "true.csv", truth, y, true=wrong_true),
        "not a radar_pyg predictions.csv": str(tmp_path / "bad.csv"),
        "No such file": str(tmp_path / "missing.csv"),
    }
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    for message, path in cases.items():
        assert per_object.main(["--root", str(root), f"m={path}"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err and err.startswith("per_object: "), (message, err)
        assert Path(path).name in err
    assert per_object.main(["--root", str(tmp_path / "nowhere"), f"m={cases['true_id differs']}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nowhere" in err and "not found" in err
    with pytest.raises(SystemExit):  # checked before anything is fitted
        difficulty.main(["--root", str(root), "--predictions", cases["true_id differs"]])
    assert "a file, not a folder" in capsys.readouterr().err
    assert per_object.main(["--root", str(root), "just-a-path.csv"]) == 2
    assert "give NAME=PATH" in capsys.readouterr().err
    assert per_object.main(["--root", str(root), "m=x.csv", "--objects", "Bus"]) == 2
    assert "--objects 'Bus'" in capsys.readouterr().err
    for argv, message in (
        (["--split", "train", "m=x.csv"], "prediction files are of the test split"),
        (["--split", "val"], "name the validation drives with --val-sequences"),
        (["--val-sequences", "sequence_1"], "give it with --split train or val"),
        (["--split", "val", "--val-sequences", "sequence_99"], "sequence_99 is not a 'train' sequence"),
        (["m=x.csv", "--speed-bins", "1,0.5"], "give increasing positive speeds"),
        (["m=x.csv", "--speed-bins", "fast"], "--speed-bins 'fast'"),
        (["m=x.csv", "--speed-bins", "0.5,nan"], "give increasing positive speeds"),
        (["--speed-bins", "0.5"], "give at least one NAME=PATH"),
    ):
        assert per_object.main(["--root", str(root), *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, (message, err)
