"""The simulator writing nuScenes (radar_pyg.sim.nuscenes, radar_pyg.io.nuscenes_writer),
checked against the official nuscenes-devkit: it loads the dataroot and gives back what
was written (tables, pcd files, boxes, poses).

The dataroot is 2 scenes x 6 s (shared: tests/conftest.py ``simulated_nuscenes``).
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from nuscenes.nuscenes import NuScenes
from nuscenes.utils.data_classes import RadarPointCloud
from nuscenes.utils.geometry_utils import points_in_box
from nuscenes.utils.splits import create_splits_scenes

from radar_pyg.io.nuscenes_pcd import PCD_FIELDS, read_radar_pcd
from radar_pyg.io.nuscenes_writer import NUSCENES_RADAR_CHANNELS, _Tokens
from radar_pyg.sim.nuscenes import simulate_nuscenes_scene

SEED, N_SCENES, DURATION = 3, 2, 6.0
ALL = dict(invalid_states=list(range(18)), dynprop_states=list(range(8)), ambig_states=list(range(5)))


@pytest.fixture(scope="module")
def root(simulated_nuscenes):
    return simulated_nuscenes(N_SCENES, DURATION, SEED)


@pytest.fixture(scope="module")
def nusc(root):
    return NuScenes("v1.0-mini", str(root), verbose=False)


@pytest.fixture(scope="module")
def scene0():
    return simulate_nuscenes_scene(SEED, 0, DURATION)


def test_devkit_loads_tables_with_official_names_and_rates(nusc):
    splits = create_splits_scenes()
    names = [s["name"] for s in nusc.scene]
    assert names[0] in splits["mini_train"] and names[1] in splits["mini_val"]
    assert len(nusc.sample) == 2 * 11  # key frames at 0.5 .. 5.5 s
    for scene in nusc.scene:
        tok, stamps = scene["first_sample_token"], []
        while tok:
            s = nusc.get("sample", tok)
            assert sorted(s["data"]) == sorted(NUSCENES_RADAR_CHANNELS)
            for ch, sd_tok in s["data"].items():
                sd = nusc.get("sample_data", sd_tok)
                assert sd["filename"].startswith(f"samples/{ch}/") and abs(sd["timestamp"] - s["timestamp"]) < 45_000
            stamps.append(s["timestamp"])
            tok = s["next"]
        assert len(stamps) == scene["nbr_samples"] and set(np.diff(stamps)) == {500_000}
    for ch in NUSCENES_RADAR_CHANNELS:
        sds = sorted((sd for sd in nusc.sample_data if sd["channel"] == ch), key=lambda r: r["timestamp"])
        dt = np.diff([sd["timestamp"] for sd in sds if sd["sample_token"] in {s["token"] for s in nusc.sample[:11]}])
        assert 72_000 - 2_500 <= np.median(dt) <= 82_000 + 2_500  # ~13 Hz
        for sd in sds:  # a sweep belongs to the following sample
            key = nusc.get("sample_data", nusc.get("sample", sd["sample_token"])["data"][ch])
            last = nusc.get("sample", sd["sample_token"])["next"] == ""
            assert sd["timestamp"] <= key["timestamp"] or last
    cats = {nusc.get("category", i["category_token"])["name"] for i in nusc.instance}
    assert {"vehicle.car", "human.pedestrian.adult"} <= cats


def test_every_pcd_reads_back_as_written_by_devkit_and_numpy(nusc, scene0):
    written = {(s.channel, s.timestamp): s.points for s in scene0.sweeps}
    first = nusc.scene[0]["log_token"]
    n_checked = 0
    for sd in nusc.sample_data:
        path = nusc.get_sample_data_path(sd["token"])
        ours = read_radar_pcd(path)
        dev = RadarPointCloud.from_file(path, **ALL).points
        np.testing.assert_array_equal(ours, dev)
        cs = nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])
        if cs["token"] == _Tokens(f"radar_pyg-sim-{SEED}")("calibrated_sensor", nusc.scene[0]["name"], sd["channel"]):
            assert nusc.get("scene", nusc.scene[0]["token"])["log_token"] == first
            rec = written[(sd["channel"], sd["timestamp"])]
            want = np.stack([rec[f].astype(np.float64) for f in PCD_FIELDS]) if len(rec) else np.zeros((18, 0))
            np.testing.assert_array_equal(ours, want)
            n_checked += 1
    assert n_checked == len(scene0.sweeps)
    sizes = [read_radar_pcd(nusc.get_sample_data_path(sd["token"])).shape[1] for sd in nusc.sample_data]
    assert 8 <= np.mean(sizes) <= 60 and max(sizes) <= 125  # much sparser than RadarScenes


def test_boxes_come_back_and_hold_their_objects_points(nusc, scene0):
    tok = _Tokens(f"radar_pyg-sim-{SEED}")
    name = nusc.scene[0]["name"]
    samples = [nusc.get("sample", tok("sample", name, i)) for i in range(len(scene0.key_times))]
    for s, boxes in zip(samples, scene0.boxes):
        assert len(s["anns"]) == len(boxes)
        for b in boxes:
            box = nusc.get_box(tok("sample_annotation", name, b.instance, samples.index(s)))
            np.testing.assert_allclose(box.center, b.translation)
            np.testing.assert_allclose(box.wlh, b.size)
            assert (
                box.name == b.category and abs(box.orientation.yaw_pitch_roll[0] - np.angle(np.exp(1j * b.yaw))) < 1e-9
            )
    # every point of a road user in a key-frame sweep lies in (the BEV of) its own box
    sweep_index = {(sw.channel, sw.timestamp): i for i, sw in enumerate(scene0.sweeps)}
    hit = total = 0
    for i, s in enumerate(samples):
        for ch, sd_tok in s["data"].items():
            sd = nusc.get("sample_data", sd_tok)
            j = sweep_index[(ch, sd["timestamp"])]
            pts, truth = read_radar_pcd(nusc.get_sample_data_path(sd_tok)), scene0.truth[j]
            _, boxes, _ = nusc.get_sample_data(sd_tok)
            inst = {tok("sample_annotation", name, b.instance, i): b.instance for b in scene0.boxes[i]}
            own_box, annotated = np.zeros(truth.size, bool), set()
            for box in boxes:
                key = inst[box.token]
                if key[0] == "actor":
                    xyz = np.vstack([pts[:2], np.full(pts.shape[1], box.center[2])])
                    own_box |= points_in_box(box, xyz, wlh_factor=1.2) & (truth == key[1])
                    annotated.add(key[1])
            mine = np.isin(truth, sorted(annotated))
            hit, total = hit + int(own_box[mine].sum()), total + int(mine.sum())
    assert total > 30 and hit / total > 0.7, (hit, total)


def test_multisweep_brings_parked_cars_to_their_boxes(nusc):
    """Ego poses and mountings are consistent: the devkit's 7-sweep aggregation puts the old
    sweeps' points of parked cars into the key frame's parked-car boxes as often as the newest."""
    by_lag = {}
    for s in nusc.sample[2:11]:
        for ch in NUSCENES_RADAR_CHANNELS:
            pc, lag = RadarPointCloud.from_file_multisweep(nusc, s, ch, "RADAR_FRONT", nsweeps=7)
            _, boxes, _ = nusc.get_sample_data(s["data"]["RADAR_FRONT"])
            parked = [b for b in boxes if "vehicle.parked" in _attrs(nusc, b.token)]
            inside = np.zeros(pc.nbr_points(), bool)
            for b in parked:
                inside |= points_in_box(b, np.vstack([pc.points[:2], np.full(pc.nbr_points(), b.center[2])]), 1.2)
            for old in (False, True):
                sel = (lag[0] > 0.25) if old else (lag[0] < 0.1)
                a, n = by_lag.get(old, (0, 0))
                by_lag[old] = (a + int(inside[sel].sum()), n + int(sel.sum()))
    new, old = (by_lag[False][0] / by_lag[False][1]), (by_lag[True][0] / by_lag[True][1])
    assert new > 0.02 and old > 0.6 * new, (new, old)


def _attrs(nusc, ann_token):
    return [nusc.get("attribute", a)["name"] for a in nusc.get("sample_annotation", ann_token)["attribute_tokens"]]


def _hashes(root):
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_cli_same_seed_same_bytes_and_clear_errors(tmp_path, capsys):
    from radar_pyg.simulate import main

    args = ["nuscenes", "--scenes", "1", "--duration", "2", "--seed", "5", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    assert _hashes(tmp_path / "a") == _hashes(tmp_path / "b")
    assert (tmp_path / "a" / "v1.0-mini" / "sample_data.json").is_file()
    assert main([*args, "--out", str(tmp_path / "a")]) == 2  # not empty
    assert "--overwrite" in capsys.readouterr().err
    assert main(["nuscenes", "--scenes", "11", "--out", str(tmp_path / "c"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "v1.0-trainval" in err


def test_radarscenes_writer_refuses_the_nuscenes_sensor_set(tmp_path):
    from radar_pyg.sim import simulate_radarscenes
    from radar_pyg.sim.nuscenes import nuscenes_config

    with pytest.raises(ValueError, match="RadarScenes has 4"):
        simulate_radarscenes(tmp_path, 1, 1.0, config=nuscenes_config(), progress=False)
