"""Tests of the radar scene simulator (radar_pyg.sim), its CLI and the built-in dataset.

Datasets are tiny (2 sequences x 4 s); the statistics test simulates 3 x 10 s in memory.
The bounds checked here are the ones documented in docs/simulator.md ("Statistics").
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from radar_pyg.classes import RADARSCENES_BENCHMARK
from radar_pyg.io.errors import DatasetFormatError
from radar_pyg.sim import SimConfig, simulate_radarscenes, simulate_sequence
from radar_pyg.sim.sequence import random_uuids

SEED, N_SEQ, DURATION = 7, 2, 4.0


@pytest.fixture(scope="module")
def tiny(simulated_dataset) -> Path:
    """A 2 x 4 s dataset written by the simulator (shared: tests/conftest.py)."""
    return simulated_dataset(N_SEQ, DURATION, SEED)


def _hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_layout_and_official_reader_returns_written_values(tiny):
    from radar_scenes.sequence import Sequence, get_training_sequences, get_validation_sequences

    data = tiny / "data"
    seqs = json.loads((data / "sequences.json").read_text())
    assert seqs["n_sequences"] == N_SEQ
    assert get_training_sequences(str(data / "sequences.json")) == ["sequence_1"]
    assert get_validation_sequences(str(data / "sequences.json")) == ["sequence_2"]
    sensors = json.loads((data / "sensors.json").read_text())
    assert [sensors[f"radar_{i}"]["yaw"] for i in (1, 2, 3, 4)] == pytest.approx([m[2] for m in SimConfig().mountings])
    for i, name in enumerate(("sequence_1", "sequence_2")):
        assert (data / name / "camera").is_dir() and not any((data / name / "camera").iterdir())
        seq = Sequence.from_json(str(data / name / "scenes.json"))
        expected = simulate_sequence(SEED, i, DURATION)
        for f in expected.radar_data.dtype.names:
            np.testing.assert_array_equal(seq.radar_data[f], expected.radar_data[f], err_msg=f)
        for f in expected.odometry.dtype.names:
            np.testing.assert_array_equal(seq.odometry_data[f], expected.odometry[f], err_msg=f)
        scans = list(seq.scenes())
        assert len(scans) == len(seq) == np.unique(expected.radar_data["timestamp"]).size
        assert sum(len(s.radar_data) for s in scans) == expected.radar_data.size
        for s in scans[:50]:
            assert np.all(s.radar_data["timestamp"] == s.timestamp)
            assert np.all(s.radar_data["sensor_id"] == s.sensor_id)
        # each sensor scans every 60-80 ms, staggered with the others
        for sid in (1, 2, 3, 4):
            t = np.array([s.timestamp for s in seq.scenes(sensor_id=sid)])
            dt = np.diff(t) * 1e-6
            assert 0.055 < dt.min() and dt.max() < 0.085
        r = seq.radar_data
        assert np.unique(r["uuid"]).size == r.size
        assert set(np.unique(r["label_id"])) <= set(range(12))
        dyn = r["label_id"] != 11
        assert np.all(r["track_id"][~dyn] == b"") and np.all(r["track_id"][dyn] != b"")
        odo_dt = np.diff(seq.odometry_data["timestamp"]) * 1e-6
        assert np.allclose(odo_dt, 0.01)


def test_our_reader_reads_every_detection(tiny):
    from radar_pyg.io.radarscenes import RadarScenesRoot, iter_windows

    ds = RadarScenesRoot(tiny)
    assert ds.sequences("train") == ["sequence_1"] and ds.sequences("validation") == ["sequence_2"]
    for i, name in enumerate(ds.sequences()):
        radar = simulate_sequence(SEED, i, DURATION).radar_data
        cls = RADARSCENES_BENCHMARK.map(radar["label_id"])
        windows = list(iter_windows(tiny, name, window_ms=500))
        assert len(windows) >= int(DURATION / 0.5) - 1
        got = np.concatenate([w.fields["uuid"] for w in windows])
        assert got.size == int((cls >= 0).sum())
        assert set(got) == {u.decode() for u in radar["uuid"][cls >= 0]}
        for w in windows:
            assert np.all(w.fields["time"] <= 0) and np.all(w.fields["time"] > -0.5)


def test_geometry_fields_are_consistent(tiny):
    """range/azimuth -> car frame -> sequence frame, and vr_compensated - vr = v_sensor . u."""
    cfg = SimConfig()
    with h5py.File(tiny / "data" / "sequence_1" / "radar_data.h5", "r") as f:
        r, odo = f["radar_data"][:], f["odometry"][:]
    mt = np.asarray(cfg.mountings)[r["sensor_id"].astype(int) - 1]
    rng_, az = r["range_sc"].astype(float), r["azimuth_sc"].astype(float)
    x_cc = mt[:, 0] + rng_ * np.cos(mt[:, 2] + az)
    y_cc = mt[:, 1] + rng_ * np.sin(mt[:, 2] + az)
    np.testing.assert_allclose(r["x_cc"], x_cc, atol=1e-3)
    np.testing.assert_allclose(r["y_cc"], y_cc, atol=1e-3)
    t = r["timestamp"].astype(float)
    ot = odo["timestamp"].astype(float)
    ex, ey = np.interp(t, ot, odo["x_seq"]), np.interp(t, ot, odo["y_seq"])
    yaw = np.interp(t, ot, np.unwrap(odo["yaw_seq"].astype(float)))
    vx, wz = np.interp(t, ot, odo["vx"]), np.interp(t, ot, odo["yaw_rate"])
    c, s = np.cos(yaw), np.sin(yaw)
    np.testing.assert_allclose(r["x_seq"], ex + c * x_cc - s * y_cc, atol=2e-3)
    np.testing.assert_allclose(r["y_seq"], ey + s * x_cc + c * y_cc, atol=2e-3)
    mx, my = c * mt[:, 0] - s * mt[:, 1], s * mt[:, 0] + c * mt[:, 1]
    svx, svy = vx * c - wz * my, vx * s + wz * mx
    ga = yaw + mt[:, 2] + az
    np.testing.assert_allclose(r["vr_compensated"] - r["vr"], svx * np.cos(ga) + svy * np.sin(ga), atol=2e-3)
    assert np.all(np.abs(az) <= np.radians(66))  # +-60 deg FOV plus azimuth noise (1.2 deg at the edge)
    assert r["range_sc"].max() <= 100.5 and r["range_sc"].min() > 0


def test_same_seed_same_bytes_and_parallel(tmp_path, tiny):
    a = simulate_radarscenes(tmp_path / "a", N_SEQ, DURATION, SEED, progress=False)
    assert _hashes(a) == _hashes(tiny)
    b = simulate_radarscenes(tmp_path / "b", N_SEQ, DURATION, SEED, workers=2, progress=False)
    assert _hashes(b) == _hashes(tiny)
    c = simulate_radarscenes(tmp_path / "c", N_SEQ, DURATION, SEED + 1, progress=False)
    ha, hc = _hashes(a), _hashes(c)
    assert ha.keys() == hc.keys()
    assert ha["data/sequence_1/radar_data.h5"] != hc["data/sequence_1/radar_data.h5"]


# Documented bounds (docs/simulator.md, "Statistics"), on 3 sequences x 10 s of seed 11.
SHARE_BOUNDS = {
    "STATIC": (0.93, 0.99),
    "CAR": (0.001, 0.05),
    "PEDESTRIAN": (0.0005, 0.02),
    "PEDESTRIAN_GROUP": (0.0005, 0.03),
    "TWO_WHEELER": (0.0, 0.015),
    "LARGE_VEHICLE": (0.0, 0.04),
}
RCS_MEAN_BOUNDS = {
    "STATIC": (-12, 4),
    "CAR": (-8, 8),
    "PEDESTRIAN": (-14, 0),
    "PEDESTRIAN_GROUP": (-14, 0),
    "TWO_WHEELER": (-12, 6),
    "LARGE_VEHICLE": (-6, 12),
}
SPEED_P99 = {"PEDESTRIAN": 5.0, "PEDESTRIAN_GROUP": 5.0, "TWO_WHEELER": 14.0, "CAR": 30.0, "LARGE_VEHICLE": 30.0}


@pytest.fixture(scope="module")
def sample():
    runs = [simulate_sequence(11, i, 10.0).radar_data for i in range(3)]
    return runs, np.concatenate(runs)


def test_statistics_within_documented_bounds(sample):
    runs, r = sample
    for radar in runs:  # points per 500 ms, 4 sensors accumulated
        ts = radar["timestamp"]
        per_window = radar.size / ((ts[-1] - ts[0]) * 1e-6 / 0.5)
        assert 2000 < per_window < 6000, per_window
    cls = RADARSCENES_BENCHMARK.map(r["label_id"])
    keep = cls >= 0
    cls, rcs, vrc = cls[keep], r["rcs"][keep], r["vr_compensated"][keep]
    share = np.bincount(cls, minlength=6) / cls.size
    for c, name in enumerate(RADARSCENES_BENCHMARK.names):
        lo, hi = SHARE_BOUNDS[name]
        assert lo <= share[c] <= hi, (name, share[c])
        m = cls == c
        if m.sum() >= 20:
            lo, hi = RCS_MEAN_BOUNDS[name]
            assert lo <= rcs[m].mean() <= hi, (name, rcs[m].mean())
            assert rcs[m].std() > 3.0  # class RCS distributions are wide and overlap
            if name in SPEED_P99:
                assert np.percentile(np.abs(vrc[m]), 99) < SPEED_P99[name], name
    static = cls == 5
    assert np.median(np.abs(vrc[static])) < 0.3
    moving_static = np.mean(np.abs(vrc[static]) > 1.0)  # ghosts and Doppler clutter
    assert 0.001 < moving_static < 0.05
    # detections are denser near: more detections in 0-25 m than in 75-100 m
    rr = r["range_sc"]
    assert (rr < 25).sum() > 2 * (rr > 75).sum()


def test_uuids_are_valid_and_deterministic():
    import uuid

    a = random_uuids(np.random.default_rng(1), 1000)
    b = random_uuids(np.random.default_rng(1), 1000)
    assert a.dtype == np.dtype("S36") and np.array_equal(a, b) and np.unique(a).size == 1000
    assert all(uuid.UUID(u.decode()).version == 4 for u in a[:20])


def test_occlusion_wall_hides_what_is_behind():
    """A wall across the boresight hides a blob behind it; without the wall it is seen."""
    from radar_pyg.sim import sensor as S

    cfg = SimConfig()
    pose = dict(sx=np.zeros(1), sy=np.zeros(1), syaw=np.zeros(1), svx=np.zeros(1), svy=np.zeros(1))

    def pairs(with_wall: bool):
        rows = [(10.0, 0.4, 10.0, -0.4, 4, 1)]  # a pole-like chord at 10 m (material 4 = pole), object 1
        if with_wall:
            rows.append((5.0, 3.0, 5.0, -3.0, 0, 2))  # building piece at 5 m facing the sensor, object 2
        a = np.array(rows)
        n = len(rows)
        return dict(
            k=np.zeros(n, int),
            ax=a[:, 0],
            ay=a[:, 1],
            bx=a[:, 2],
            by=a[:, 3],
            radius=np.zeros(n),
            two_sided=np.zeros(n, bool),
            material=a[:, 4].astype(int),
            obj=a[:, 5].astype(int),
            rcs_off=np.full(n, 20.0),
            corner=np.zeros(n, int),
            dyn=np.full(n, -1),
        )

    seen = {}
    for wall in (False, True):
        rng = np.random.default_rng(0)
        vp = S.visible_pieces(pairs(wall), pose, cfg)
        hits = 0
        for _ in range(30):
            cl = S.cells(rng, vp, pose, cfg)
            det = S.detect(rng, cl, vp, S.zbuffer(vp, 1, cfg), cfg)
            hits += int((vp["obj"][cl["pair"][det]] == 1).sum())
        seen[wall] = hits
    assert seen[False] > 20 and seen[True] == 0


def test_bad_arguments_give_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="sequences"):
        simulate_radarscenes(tmp_path, 0, 1.0, 0, progress=False)
    with pytest.raises(ValueError, match="duration"):
        simulate_radarscenes(tmp_path, 1, -1.0, 0, progress=False)
    with pytest.raises(ValueError, match="unknown parameter"):
        SimConfig().with_overrides(no_such=1)
    with pytest.raises(ValueError, match="fov"):
        SimConfig(fov=2.0)
    existing = simulate_radarscenes(tmp_path / "ds", 1, 0.5, 0, progress=False)
    with pytest.raises(ValueError, match="not empty"):
        simulate_radarscenes(existing, 1, 0.5, 0, progress=False)
    simulate_radarscenes(existing, 1, 0.5, 0, progress=False, overwrite=True)


def test_cli_writes_a_dataset(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    out = tmp_path / "cli"
    cmd = [
        sys.executable,
        "-m",
        "radar_pyg.simulate",
        "radarscenes",
        "--out",
        str(out),
        "--sequences",
        "2",
        "--duration",
        "1.5",
        "--seed",
        "3",
        "--no-progress",
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0, p.stderr
    assert (out / "data" / "sequence_2" / "radar_data.h5").is_file()
    assert _hashes(out) == _hashes(simulate_radarscenes(tmp_path / "api", 2, 1.5, 3, progress=False))
    bad_cmd = [
        sys.executable,
        "-m",
        "radar_pyg.simulate",
        "radarscenes",
        "--out",
        str(tmp_path / "bad"),
        "--sequences",
        "0",
        "--no-progress",
    ]
    bad = subprocess.run(bad_cmd, capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines()[-1].startswith("error: sequences")


def test_builtin_root_is_generated_once_and_atomically(tmp_path, monkeypatch):
    from radar_pyg.data import builtin

    root = builtin.builtin_root("sim-tiny", cache_dir=tmp_path, progress=False)
    assert root.parent == tmp_path and root.name.startswith("sim-tiny-")
    stamp = (root / "data" / "sequences.json").stat().st_mtime_ns
    monkeypatch.setenv(builtin.CACHE_ENV, str(tmp_path))
    assert builtin.builtin_root("sim-tiny", progress=False) == root
    assert (root / "data" / "sequences.json").stat().st_mtime_ns == stamp
    assert [p for p in tmp_path.iterdir() if p.name.startswith(".") or ".tmp-" in p.name] == []
    assert builtin.resolve_root(str(root)) == root
    # an interrupted generation leaves nothing behind
    other = tmp_path / "other"

    def boom(out, *a, **k):
        (Path(out) / "data").mkdir(parents=True)
        raise KeyboardInterrupt

    import radar_pyg.sim

    monkeypatch.setattr(radar_pyg.sim, "simulate_radarscenes", boom)
    with pytest.raises(KeyboardInterrupt):
        builtin.builtin_root("sim-tiny", cache_dir=other, progress=False)
    assert list(other.iterdir()) == []
    with pytest.raises(ValueError, match="unknown built-in"):
        builtin.builtin_root("nope", cache_dir=other)


def test_resolve_root_never_replaces_a_given_path(tmp_path):
    from radar_pyg.data.builtin import resolve_root

    with pytest.raises(DatasetFormatError, match="not found"):
        resolve_root(str(tmp_path / "missing"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetFormatError, match="not a RadarScenes root"):
        resolve_root(tmp_path / "empty")


def test_explicit_categories_are_checked(tmp_path):
    from radar_pyg.sim import simulate_radarscenes

    with pytest.raises(ValueError, match="categories: need 2 entries"):
        simulate_radarscenes(tmp_path / "a", 2, 1.0, categories=["train"], progress=False)
    with pytest.raises(ValueError, match="each 'train' or 'validation'"):
        simulate_radarscenes(tmp_path / "b", 2, 1.0, categories=["train", "test"], progress=False)
