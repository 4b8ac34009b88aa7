"""radar_pyg.run configuration errors: wrong keys and values as one-line errors (exit status 2),
in process and through ``python -m radar_pyg.fit``, on the tiny run of ``tests/fixtures_cli.py``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fixtures_cli import REPO, fit
from radar_pyg.run import RadarCLI

pytestmark = pytest.mark.filterwarnings("ignore:LightningCLI's args parameter is intended")


@pytest.fixture(autouse=True)
def _cli_env(cli_env):
    """One torch thread and no inherited run folder (tests/conftest.py)."""


# ----------------------------------------------------------------------------- configuration
@pytest.mark.parametrize(
    "args, expected, hint",
    [
        (["--trainer.max_epoch", "3"], "--trainer.max_epoch", "did you mean 'trainer.max_epochs'?"),  # no abbreviation
        (["--model.model.init_args.kk", "3"], "'kk' is not accepted", "did you mean 'k'?"),
        (["--data.init_args.num_pointz", "3"], "'num_pointz' is not accepted", "did you mean 'num_points'?"),
    ],
)
def test_wrong_key_is_a_clear_error(tiny, capsys, args, expected, hint):
    with pytest.raises(SystemExit) as exit_:
        fit(tiny, "typo", *args)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert expected in err
    assert err == f"error: {' '.join(args)}: " + err.split(": ", 2)[2]  # one line: key and value first
    assert err.endswith(hint) and "\n" not in err and "usage:" not in err


def test_wrong_key_in_yaml_names_the_key(tiny, capsys):
    bad = Path(tiny["base"]) / "bad.yaml"
    bad.write_text("trainer:\n  max_epoch: 3\n")
    with pytest.raises(SystemExit):
        RadarCLI(args=["fit", "--config", tiny["config"], "--config", str(bad)])
    assert "does not accept option 'trainer.max_epoch'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--data.init_args.features", "thesiss"], "error: AssembleFeatures: unknown preset 'thesiss'"),
        (["--ckpt_path", "nowhere.ckpt"], "error: --ckpt_path nowhere.ckpt: no such checkpoint file"),
        (["--data.init_args.num_points", "-5"], "error: RadarDataModule: num_points must be an integer >= 1, got -5"),
        (["--trainer.max_epochs", "abc"], "error: --trainer.max_epochs abc: expected an int"),
        (["--trainer.accelerator", "tpux"], "error: You selected an invalid accelerator name"),  # no folder left
    ],
)
def test_bad_value_is_a_one_line_error(tiny, capsys, args, expected):
    with pytest.raises(SystemExit) as exit_:
        fit(tiny, "badvalue", *args)
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and err.startswith(expected) and "\n" not in err
    assert not (tiny["runs"] / "badvalue").exists()  # no empty run folder left behind


def test_bad_value_names_the_key_that_set_it(tiny, capsys):
    with pytest.raises(SystemExit):
        fit(tiny, "badvalue", "--data.init_args.num_points", "-5")
    assert capsys.readouterr().err.strip().endswith("(set by --data.init_args.num_points -5)")


@pytest.mark.parametrize(
    "args, expected",
    [
        (
            ["--data.init_args.num_pointz", "5"],
            "error: --data.init_args.num_pointz 5: option 'num_pointz' is not accepted by "
            "radar_pyg.data.datamodule.RadarDataModule; did you mean 'num_points'?",
        ),
        (
            ["--data.init_args.num_points", "-5"],
            "error: RadarDataModule: num_points must be an integer >= 1, got -5 "
            "(set by --data.init_args.num_points -5)",
        ),
    ],
)
def test_python_m_fit_config_error_is_one_line(tiny, args, expected):
    """The user's path: no usage block, no traceback, the error as the last line, exit status 2."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, "-m", "radar_pyg.fit", "--config", tiny["config"], *args],
        cwd=tiny["base"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == expected
    assert "Traceback" not in proc.stderr and "usage:" not in proc.stderr


def test_missing_dataset_root_is_a_one_line_error(tiny, capsys):
    with pytest.raises(SystemExit) as exit_:
        fit(tiny, "noroot", "--data.init_args.root", str(tiny["base"] / "nowhere"))
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and err[-1].startswith(f"error: {tiny['base'] / 'nowhere'}: dataset root not found")
    assert not (tiny["runs"] / "noroot").exists()  # stopped before a run folder was made


def test_test_with_no_trained_run_is_a_clear_error(tiny, capsys):
    with pytest.raises(SystemExit):
        RadarCLI(args=["test", "--config", tiny["config"], "--run.name", "never", "--ckpt_path", "best"])
    assert "no checkpoints/best*.ckpt in any run of 'never'" in capsys.readouterr().err


def test_two_fits_in_the_same_second_write_to_folders_of_their_own(tiny, cli_env, monkeypatch):
    """The timestamp is the folder name. Two processes started together both plan it before
    either has made it (emulated: planning sees no existing folder); the second to claim it
    takes <stamp>-2 instead of writing into the first one's folder."""
    from radar_pyg.run import run_dir as run_dir_module

    monkeypatch.setattr(run_dir_module.time, "strftime", lambda fmt, *a: "20261225-000000")
    monkeypatch.setattr(
        run_dir_module, "new_version", lambda root, name, suffix="", stamp=None: (stamp or "20261225-000000") + suffix
    )
    short = ("--trainer.max_epochs", "1", "--trainer.limit_train_batches", "1", "--run.test_after_fit", "false")
    first = fit(tiny, "samesecond", *short)
    second = fit(tiny, "samesecond", *short)
    assert Path(first.run_dir).name == "20261225-000000" and Path(second.run_dir).name == "20261225-000000-2"
    for cli in (first, second):  # each wrote its own checkpoint into its own folder
        assert (Path(cli.run_dir) / "checkpoints" / "last.ckpt").is_file()


def test_a_bad_value_leaves_no_folder_with_a_given_version_either(tiny, capsys):
    with pytest.raises(SystemExit):
        fit(tiny, "badversion", "--run.version", "mine", "--data.init_args.num_points", "-5")
    assert not (tiny["runs"] / "badversion").exists()
