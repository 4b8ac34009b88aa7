"""radar_pyg.run.run_dir: where a run writes and which checkpoint it loads (no Lightning, no training)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from radar_pyg.run.run_dir import (
    RunFolderError,
    RunPlan,
    claim_run_dir,
    experiment_name,
    latest_run,
    new_version,
    plan_run,
    release_run_dir,
    run_of_checkpoint,
)


def make_run(root: Path, name: str, version: str, *checkpoints: str, age: float = 0.0) -> Path:
    """A run folder with empty checkpoint files, ``age`` seconds old."""
    run = root / name / version
    (run / "checkpoints").mkdir(parents=True)
    for ckpt in checkpoints:
        path = run / "checkpoints" / ckpt
        path.write_bytes(b"")
        stamp = time.time() - age
        os.utime(path, (stamp, stamp))
    return run


def test_experiment_name_prefers_name_then_config_then_model():
    assert experiment_name("mine", ["a/b.yaml"], "radar_pyg.nn.DGCNN") == "mine"
    assert experiment_name(None, ["a/base.yaml", "experiments/radar_dgcnn.yaml"]) == "radar_dgcnn"
    assert experiment_name(None, [], "radar_pyg.nn.DGCNN") == "dgcnn"
    assert experiment_name(None) == "radar_pyg"


def test_latest_run_is_the_one_with_the_newest_checkpoint(tmp_path):
    make_run(tmp_path, "e", "old", "last.ckpt", age=100)
    new = make_run(tmp_path, "e", "new", "last.ckpt", age=10)
    make_run(tmp_path, "e", "none")
    make_run(tmp_path, "e", "best-only", "best-epoch001-f10.5000.ckpt", age=1)
    assert latest_run(str(tmp_path), "e") == str(new)
    assert latest_run(str(tmp_path), "e", "best*.ckpt").endswith("best-only")
    assert latest_run(str(tmp_path), "other") is None


def test_run_of_checkpoint(tmp_path):
    run = make_run(tmp_path, "e", "v", "last.ckpt")
    assert run_of_checkpoint(str(run / "checkpoints" / "last.ckpt")) == str(run.resolve())
    assert run_of_checkpoint(str(tmp_path / "loose.ckpt")) is None


def test_new_version_never_reuses_a_folder(tmp_path):
    assert new_version(str(tmp_path), "e", "-test", stamp="S") == "S-test"
    (tmp_path / "e" / "S-test").mkdir(parents=True)
    assert new_version(str(tmp_path), "e", "-test", stamp="S") == "S-test-2"
    (tmp_path / "e" / "S-test-2").mkdir()
    assert new_version(str(tmp_path), "e", "-test", stamp="S") == "S-test-3"


def test_plan_new_fit_and_new_test_folders(tmp_path):
    fit = plan_run("fit", str(tmp_path), "e")
    assert isinstance(fit, RunPlan) and fit.ckpt_path is None and fit.note is None
    assert Path(fit.run_dir).parent == tmp_path / "e" and not Path(fit.run_dir).name.endswith("-fit")
    assert plan_run("validate", str(tmp_path), "e").run_dir.endswith("-validate")
    assert not (tmp_path / "e").exists()  # planning creates nothing


def test_runs_planned_in_the_same_second_claim_folders_of_their_own(tmp_path):
    """Two processes that plan in the same second plan the same name (nothing exists yet);
    claiming makes each folder with os.mkdir, so the second gets <stamp>-2, the third -3."""
    plan = plan_run("fit", str(tmp_path), "e")
    stamp = plan.stamp
    assert stamp is not None and Path(plan.run_dir).name == stamp and not (tmp_path / "e").exists()
    claimed = [claim_run_dir(plan) for _ in range(3)]  # three processes with the same plan
    assert [Path(c).name for c in claimed] == [stamp, f"{stamp}-2", f"{stamp}-3"]
    assert all(Path(c).is_dir() and not any(Path(c).iterdir()) for c in claimed)
    given = RunPlan(str(tmp_path / "e" / "mine"), "e")  # a given version: made if missing, reused
    assert claim_run_dir(given) == claim_run_dir(given) == given.run_dir and Path(given.run_dir).is_dir()


def test_release_removes_only_empty_folders(tmp_path):
    run = tmp_path / "e" / "v1"
    run.mkdir(parents=True)
    release_run_dir(str(run))
    assert not (tmp_path / "e").exists()  # the run folder, then its empty experiment folder
    keep, other = tmp_path / "e" / "v2", tmp_path / "e" / "v3"
    (keep / "checkpoints").mkdir(parents=True)
    other.mkdir()
    release_run_dir(str(keep))
    release_run_dir(str(other))
    assert keep.is_dir() and not other.exists() and (tmp_path / "e").is_dir()  # written to: kept


def test_plan_fit_resume_last(tmp_path):
    run = make_run(tmp_path, "e", "v1", "last.ckpt", "best-epoch000-f10.1000.ckpt")
    plan = plan_run("fit", str(tmp_path), "e", ckpt_path="last")
    assert plan.run_dir == str(run) and plan.ckpt_path == str(run / "checkpoints" / "last.ckpt")
    nothing = plan_run("fit", str(tmp_path), "fresh", ckpt_path="last")
    assert nothing.ckpt_path is None and "starting a new run" in nothing.note


def test_plan_fit_from_a_checkpoint_file_resumes_its_run(tmp_path):
    run = make_run(tmp_path, "e", "v1", "best-epoch003-f10.4000.ckpt")
    ckpt = str(run / "checkpoints" / "best-epoch003-f10.4000.ckpt")
    plan = plan_run("fit", str(tmp_path), "e", ckpt_path=ckpt)
    assert plan.run_dir == str(run.resolve()) and plan.ckpt_path == ckpt


def test_plan_version_and_inherited_folder(tmp_path):
    assert plan_run("fit", str(tmp_path), "e", version="v9").run_dir == str(tmp_path / "e" / "v9")
    assert plan_run("fit", str(tmp_path), "e", version="v9", inherited_run_dir="/x/y").run_dir == "/x/y"


def test_plan_test_best_takes_the_newest_best_of_the_experiment(tmp_path):
    make_run(tmp_path, "e", "v1", "best-epoch001-f10.3000.ckpt", age=50)
    run2 = make_run(tmp_path, "e", "v2", "best-epoch002-f10.2000.ckpt", age=5)
    plan = plan_run("test", str(tmp_path), "e", ckpt_path="best")
    assert plan.ckpt_path == str(run2 / "checkpoints" / "best-epoch002-f10.2000.ckpt")
    assert plan.run_dir.endswith("-test") and plan.run_dir != str(run2)


@pytest.mark.parametrize(
    "sub, ckpt, expected",
    [
        ("test", "best", "--ckpt_path best: no checkpoints/best*.ckpt in any run of 'e'"),
        ("validate", "last", "--ckpt_path last: no checkpoints/last.ckpt in any run of 'e'"),
        ("fit", "nowhere.ckpt", "--ckpt_path nowhere.ckpt: no such checkpoint file"),
    ],
)
def test_plan_errors_name_the_option_and_the_fix(tmp_path, sub, ckpt, expected):
    with pytest.raises(RunFolderError, match="^" + expected.replace("*", r"\*").replace(".", r"\.")) as error:
        plan_run(sub, str(tmp_path), "e", ckpt_path=ckpt)
    assert "\n" not in str(error.value) and ("train first" in str(error.value) or "pass a .ckpt" in str(error.value))
