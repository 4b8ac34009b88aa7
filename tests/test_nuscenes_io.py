"""The nuScenes reader (radar_pyg.io.nuscenes): windows per key frame, checked against the
official devkit on the simulated dataroot and against closed-form values on a hand-made
one (tests/fixtures_nuscenes.py); bad input gives one-line errors or counted skips."""

from __future__ import annotations

import json
import shutil
import warnings

import numpy as np
import pytest
from nuscenes.utils.data_classes import RadarPointCloud
from nuscenes.utils.geometry_utils import points_in_box

from fixtures_nuscenes import SCENE, T0, write_handmade
from radar_pyg.classes import NUSCENES_THESIS
from radar_pyg.io.errors import DatasetFormatError
from radar_pyg.io.nuscenes import (
    NUSCENES_LABELS,
    NuScenesFormatWarning,
    NuScenesRoot,
    filter_states,
    iter_windows,
    plan_sweep_boxes,
    read_window,
    scene_plan,
)
from radar_pyg.io.nuscenes_boxes import quat_to_matrix
from radar_pyg.io.window import window_to_data

SEED, N_SCENES, DURATION = 3, 2, 6.0


@pytest.fixture(scope="module")
def sim_root(simulated_nuscenes):
    return NuScenesRoot(simulated_nuscenes(N_SCENES, DURATION, SEED))


@pytest.fixture(scope="module")
def handmade(tmp_path_factory):
    return write_handmade(tmp_path_factory.mktemp("nusc-handmade") / "nuscenes")


def _copy(handmade, tmp_path):
    return shutil.copytree(handmade, tmp_path / "copy")


def test_handmade_window_has_the_closed_form_values(handmade):
    w = read_window(handmade, SCENE, 1)
    f = w.fields
    assert w.sequence == SCENE and w.timestamp == T0 + 1_000_000 and len(w) == 10
    static = f["label_id"] == NUSCENES_LABELS.index("none")
    np.testing.assert_allclose(f["x"][static], 20.0, atol=1e-4)  # ego-motion compensated
    np.testing.assert_allclose(f["y"][static], 2.0, atol=1e-4)
    np.testing.assert_allclose(np.sort(f["time"][static]), [-0.4, -0.3, -0.2, -0.1, 0.0], atol=1e-6)
    np.testing.assert_allclose(f["vr_compensated"][static], 0.0, atol=1e-6)
    r = np.hypot(20.0 - 3.4, 2.0)
    np.testing.assert_allclose(f["vr"][static][f["time"][static] == 0], -10.0 * (20.0 - 3.4) / r, rtol=1e-5)
    car = ~static
    assert set(f["label_id"][car]) == {NUSCENES_LABELS.index("vehicle.car")} and set(f["class_id"][car]) == {0}
    t = f["time"][car] + 1.0
    np.testing.assert_allclose(f["x"][car], 2.0 + 5.0 * t, atol=1e-4)
    np.testing.assert_allclose(f["y"][car], -3.0, atol=1e-4)
    np.testing.assert_allclose(f["vx_comp"][car], 5.0, atol=1e-5)
    assert len(set(f["track_id"][car])) == 1 and set(f["track_id"][static]) == {""}
    assert len(set(f["uuid"])) == 10 and set(f["sensor_id"]) == {1}
    assert set(f["class_id"][static]) == {3}  # None; the pedestrian box holds no point: no Pedestrian
    data = window_to_data(w)
    assert data.pos.shape == (10, 3) and data.y.tolist() == f["class_id"].tolist()


def test_handmade_splits_and_first_window(handmade):
    root = NuScenesRoot(handmade)
    assert root.scenes("train") == [SCENE] and root.scenes("val") == []
    with pytest.raises(ValueError, match="choose one of"):
        root.scenes("validation")
    w0 = read_window(root, SCENE, 0)
    assert len(w0) == 2 * 5  # sweeps t = 0.1 .. 0.5 (t > t_ref - 500 ms)


def test_window_poses_are_the_reference_ego_poses_and_carry_a_static_point(handmade, sim_root):
    from radar_pyg.clustering.follow import car_to_car

    root = NuScenesRoot(handmade)
    poses = root.window_poses(SCENE)
    assert list(poses) == [0, 1] and np.allclose(poses[0], (5.0, 0.0, 0.0)) and np.allclose(poses[1], (10.0, 0.0, 0.0))
    # the static reflector at global (30, 2): (25, 2) in window 0's car frame, (20, 2) in window 1's
    assert np.allclose(car_to_car(np.array([[25.0, 2.0]]), poses[0], poses[1]), [[20.0, 2.0]])
    for scene in sim_root.scenes():  # simulated drives: the pose of the windows' car frame
        poses, plan = sim_root.window_poses(scene), scene_plan(sim_root, scene)
        assert sorted(poses) == [s["index"] for s in plan["samples"]]
        for s in plan["samples"]:
            x, y, yaw = poses[s["index"]]
            assert np.allclose((x, y), s["t"][:2]) and np.isclose(yaw, np.arctan2(s["R"][1, 0], s["R"][0, 0]))


def test_windows_match_the_devkit_multisweep_and_points_in_box(sim_root):
    nusc = sim_root.nusc
    scene = sim_root.scenes("train")[0]
    plan = scene_plan(sim_root, scene)
    windows = {w.index: w for w in iter_windows(sim_root, scene)}
    checked = 0
    for s in plan["samples"][1:]:
        w, sample = windows[s["index"]], nusc.get("sample", s["token"])
        ref_sd = nusc.get("sample_data", sample["data"]["RADAR_FRONT"])
        ref_cs = nusc.get("calibrated_sensor", ref_sd["calibrated_sensor_token"])
        R_cs, t_cs = quat_to_matrix(np.array(ref_cs["rotation"])), np.array(ref_cs["translation"])
        xs, ts, labels, tracks = [], [], [], []
        for ch in sorted(sample["data"]):
            sid = [sw for sw in s["sweeps"] if sw["token"] == sample["data"][ch]][0]["sensor_id"]
            nsweeps = sum(sw["sensor_id"] == sid for sw in s["sweeps"])
            pc, lag = RadarPointCloud.from_file_multisweep(nusc, sample, ch, "RADAR_FRONT", nsweeps, 0.0)
            xs.append((R_cs @ pc.points[:3]).T + t_cs)
            ts.append(-lag[0])
            sd = nusc.get("sample_data", sample["data"][ch])
            for _ in range(nsweeps):  # labels per sweep, from the devkit's boxes in the sensor frame
                pts = RadarPointCloud.from_file(nusc.get_sample_data_path(sd["token"])).points
                _, boxes, _ = nusc.get_sample_data(sd["token"])
                lab, trk = np.full(pts.shape[1], 23), np.full(pts.shape[1], "", dtype=object)
                best = np.full(pts.shape[1], np.inf)
                for b in boxes:
                    m = points_in_box(b, np.vstack([pts[:2], np.full(pts.shape[1], b.center[2])]), wlh_factor=1.2)
                    d = np.hypot(pts[0] - b.center[0], pts[1] - b.center[1])
                    m &= d < best
                    best[m], lab[m] = d[m], NUSCENES_LABELS.index(b.name)
                    trk[m] = nusc.get("sample_annotation", b.token)["instance_token"]
                labels.append(lab), tracks.append(trk)
                if sd["prev"]:
                    sd = nusc.get("sample_data", sd["prev"])
        ref = np.concatenate(xs)
        got = np.stack([w.fields["x"], w.fields["y"]], 1)
        a, b = np.lexsort(ref[:, :2].T), np.lexsort(got.T)
        np.testing.assert_allclose(got[b], ref[a, :2], atol=2e-3)
        np.testing.assert_allclose(np.sort(w.fields["time"]), np.sort(np.concatenate(ts)), atol=1e-6)
        ref = ref.astype(np.float32)  # the window's precision, so both sort alike
        a = np.lexsort(ref[:, :2].T)
        assert np.array_equal(w.fields["label_id"][b], np.concatenate(labels)[a])
        assert np.array_equal(w.fields["track_id"][b], np.concatenate(tracks).astype(str)[a])
        checked += len(w)
    assert checked > 1000


def test_sweep_boxes_are_the_devkits_interpolated_boxes(sim_root):
    nusc = sim_root.nusc
    plan = scene_plan(sim_root, sim_root.scenes("val")[0])
    n = 0
    for s in plan["samples"][2:5]:
        padded = plan_sweep_boxes(plan, s["sweeps"])
        for j, sw in enumerate(s["sweeps"]):
            ours = padded.boxes(j)
            dev = nusc.get_boxes(sw["token"])
            assert len(dev) == len(ours)
            tokens = [plan["instances"][i] for i in ours.instance]
            for b, tok, c, q in zip(dev, tokens, ours.centre, ours.quat):
                assert nusc.get("sample_annotation", b.token)["instance_token"] == tok
                np.testing.assert_allclose(c, b.center, atol=1e-9)
                np.testing.assert_allclose(quat_to_matrix(q), b.orientation.rotation_matrix, atol=1e-9)
                n += 1
    assert n > 100


def test_filters_are_the_devkits_and_its_class_state_is_restored(sim_root, handmade, tmp_path):
    R = RadarPointCloud
    saved = (R.invalid_states, R.dynprop_states, R.ambig_states)
    try:
        R.invalid_states, R.dynprop_states, R.ambig_states = [0, 4], [1], [3]
        assert filter_states("default") == ((0,), tuple(range(7)), (3,))
        assert filter_states("none") == (tuple(range(18)), tuple(range(8)), tuple(range(5)))
        scene = sim_root.scenes("val")[0]
        n_all = sum(len(w) for w in iter_windows(sim_root, scene, filters="none"))
        n_def = sum(len(w) for w in iter_windows(sim_root, scene))
        n_mov = sum(len(w) for w in iter_windows(sim_root, scene, filters={"dynprop_states": [0, 2, 6]}))
        assert n_all > n_def > n_mov > 0
        bad = _copy(handmade, tmp_path)
        pcd = next((bad / "samples" / "RADAR_FRONT").iterdir())
        pcd.write_bytes(pcd.read_bytes()[:-40])
        with pytest.raises(DatasetFormatError):
            list(iter_windows(bad, SCENE, filters="none"))
        assert (R.invalid_states, R.dynprop_states, R.ambig_states) == ([0, 4], [1], [3])
    finally:
        R.invalid_states, R.dynprop_states, R.ambig_states = saved


def _one_line(err: Exception, *parts: str) -> None:
    msg = str(err)
    assert "\n" not in msg, msg
    for p in parts:
        assert p in msg, msg


def test_bad_dataroots_give_one_line_errors(handmade, tmp_path):
    with pytest.raises(DatasetFormatError) as e:
        NuScenesRoot(handmade, "v1.0-trainval")
    _one_line(e.value, "v1.0-trainval", "found version folders ['v1.0-mini']")
    with pytest.raises(DatasetFormatError) as e:
        NuScenesRoot(tmp_path / "nowhere")
    _one_line(e.value, "nowhere", "dataroot not found")
    bad = _copy(handmade, tmp_path)
    (bad / "v1.0-mini" / "visibility.json").unlink()
    with pytest.raises(DatasetFormatError) as e:
        NuScenesRoot(bad)
    _one_line(e.value, "visibility.json", "missing table", "re-extract")
    (bad / "v1.0-mini" / "visibility.json").write_text("[{")
    with pytest.raises(DatasetFormatError) as e:
        NuScenesRoot(bad)
    _one_line(e.value, "visibility.json", "not valid JSON")


@pytest.mark.parametrize(
    "corrupt, words",
    [
        (lambda b: b[: len(b) - 60], ["truncated", "re-download"]),
        (lambda b: b.replace(b"DATA binary", b"DATA ascii"), ["binary"]),
        (lambda b: b.replace(b"FIELDS x y z dyn_prop", b"FIELDS x y z intensity"), ["FIELDS", "18 radar fields"]),
        (lambda b: b"not a point cloud at all", ["header"]),
    ],
)
def test_truncated_or_foreign_pcd_names_the_file(handmade, tmp_path, corrupt, words):
    bad = _copy(handmade, tmp_path)
    pcd = sorted((bad / "sweeps" / "RADAR_FRONT").iterdir())[-1]
    pcd.write_bytes(corrupt(pcd.read_bytes()))
    with pytest.raises(DatasetFormatError) as e:
        list(iter_windows(bad, SCENE))
    _one_line(e.value, pcd.name, *words)


def test_missing_sweep_file_or_map_mask_names_the_file(handmade, tmp_path):
    bad = _copy(handmade, tmp_path)
    pcd = sorted((bad / "sweeps" / "RADAR_FRONT").iterdir())[-1]
    pcd.unlink()
    with pytest.raises(DatasetFormatError) as e:
        list(iter_windows(bad, SCENE))
    _one_line(e.value, pcd.name, "radar sweep file not found", "restore")
    maps = json.loads((bad / "v1.0-mini" / "map.json").read_text())
    (bad / maps[0]["filename"]).unlink()
    with pytest.raises(DatasetFormatError) as e:
        NuScenesRoot(bad)
    _one_line(e.value, maps[0]["filename"].split("/")[-1], "map mask missing", "restore the maps/ folder")


def test_sample_without_radar_is_skipped_with_a_count(handmade, tmp_path):
    bad = _copy(handmade, tmp_path)
    path = bad / "v1.0-mini" / "sample_data.json"
    sds = json.loads(path.read_text())
    first = sorted({sd["sample_token"] for sd in sds if sd["is_key_frame"]}, key=lambda t: t)[0]
    for sd in sds:
        if sd["sample_token"] == first:
            sd["is_key_frame"] = False
    path.write_text(json.dumps(sds))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ws = list(iter_windows(bad, SCENE))
    assert len(ws) == 1
    msgs = [str(c.message) for c in caught if issubclass(c.category, NuScenesFormatWarning)]
    assert len(msgs) == 1 and "skipped 1 samples without radar" in msgs[0] and "\n" not in msgs[0]


def test_unknown_category_and_bad_box_name_the_table(handmade, tmp_path):
    bad = _copy(handmade, tmp_path)
    path = bad / "v1.0-mini" / "category.json"
    cats = json.loads(path.read_text())
    for c in cats:
        if c["name"] == "vehicle.car":
            c["name"] = "vehicle.hovercraft"
    path.write_text(json.dumps(cats))
    with pytest.raises(DatasetFormatError) as e:
        list(iter_windows(bad, SCENE))
    _one_line(e.value, "category.json", "vehicle.hovercraft", "nuscenes_thesis", "ClassMapping")
    table = {**NUSCENES_THESIS.table, "vehicle.hovercraft": 0}
    mapping = type(NUSCENES_THESIS)("custom", NUSCENES_THESIS.names, table)
    assert len(read_window(bad, SCENE, 1, mapping=mapping)) == 10
    path = bad / "v1.0-mini" / "sample_annotation.json"
    anns = json.loads(path.read_text())
    anns[0]["size"] = [2.0, 0.0, 1.6]
    path.write_text(json.dumps(anns))
    with pytest.raises(DatasetFormatError) as e:
        list(iter_windows(bad, SCENE, mapping=mapping))
    _one_line(e.value, "sample_annotation.json", anns[0]["token"], "fix its size")


def test_a_pcd_header_off_the_standard_layout_reads_the_same(handmade, tmp_path):
    from radar_pyg.io.nuscenes_pcd import read_radar_records

    src = sorted((handmade / "sweeps" / "RADAR_FRONT").iterdir())[-1]
    raw = src.read_bytes()
    odd = tmp_path / "odd.pcd"  # trailing blanks: not the writer's exact header, still a radar pcd
    odd.write_bytes(raw.replace(b"HEIGHT 1\n", b"HEIGHT 1  \n").replace(b"VERSION 0.7\n", b"VERSION 0.7 \n"))
    a, b = read_radar_records(src), read_radar_records(odd)
    assert len(a) == 2 and a.tobytes() == b.tobytes()
    assert np.array_equal(RadarPointCloud.from_file(str(odd)).points, RadarPointCloud.from_file(str(src)).points)


def test_a_box_with_no_points_labels_nothing_and_is_no_skip(handmade, tmp_path):
    """The pedestrian box of the hand-made dataroot holds no detection (module doc: such a box
    labels nothing, neither an error nor a skip): the windows equal those of a copy without it."""
    bare = _copy(handmade, tmp_path)
    table = bare / "v1.0-mini"
    anns = json.loads((table / "sample_annotation.json").read_text())
    insts = json.loads((table / "instance.json").read_text())
    cats = {c["token"]: c["name"] for c in json.loads((table / "category.json").read_text())}
    ped = {i["token"] for i in insts if cats[i["category_token"]] == "human.pedestrian.adult"}
    assert len(ped) == 1 and sum(a["instance_token"] in ped for a in anns) == 2
    (table / "sample_annotation.json").write_text(json.dumps([a for a in anns if a["instance_token"] not in ped]))
    (table / "instance.json").write_text(json.dumps([i for i in insts if i["token"] not in ped]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", NuScenesFormatWarning)
        with_box, without = list(iter_windows(handmade, SCENE)), list(iter_windows(bare, SCENE))
    assert [w.index for w in with_box] == [w.index for w in without] == [0, 1]
    for a, b in zip(with_box, without):
        assert a.fields.keys() == b.fields.keys()
        for k in a.fields:
            np.testing.assert_array_equal(a.fields[k], b.fields[k], err_msg=k)
    assert NUSCENES_LABELS.index("human.pedestrian.adult") not in np.concatenate(
        [w.fields["label_id"] for w in with_box]
    )
