"""radar_pyg.run pieces without a run: config-error lines, elapsed time, the schedule length,
the metrics.csv logger across a resume, the detection positions of a window."""

from __future__ import annotations

import pytest
import torch
from lightning.pytorch import Trainer

from fixtures_cli import read_csv
from radar_pyg.run.config_errors import class_parameters, nearest, parse_error_line, value_error_line
from radar_pyg.run.console import format_elapsed
from radar_pyg.run.csv_logger import RunCSVLogger
from radar_pyg.run.positions import window_detection_positions


@pytest.mark.parametrize(
    "seconds, text", [(4.24, "4.2 s"), (59.94, "59.9 s"), (432.4, "7 min 12 s"), (3725, "1 h 02 min 05 s")]
)
def test_format_elapsed(seconds, text):
    assert format_elapsed(seconds) == text


def test_nearest_and_class_parameters():
    assert nearest("num_pointz", ["num_points", "num_workers", "root"]) == "num_points"
    assert nearest("zzz", ["num_points"]) is None
    assert "num_points" in class_parameters("radar_pyg.data.RadarDataModule")
    assert class_parameters("radar_pyg.no.Such") == []


JSONARGPARSE_NOT_ACCEPTED = """Parser key "data":
  Does not validate against any of the Union subtypes
  Subtypes: [<class 'lightning.pytorch.core.datamodule.LightningDataModule'>, <class 'NoneType'>]
  Errors:
    - Problem with given class_path 'radar_pyg.data.RadarDataModule':
        Option 'num_pointz' is not accepted
    - Expected a <class 'NoneType'>
  Given value type: <class 'jsonargparse._util.NestedArg'>
  Given value: NestedArg(key='num_pointz', val='5')"""

JSONARGPARSE_LITERAL = """Parser key "data":
  Does not validate against any of the Union subtypes
  Subtypes: [<class 'lightning.pytorch.core.datamodule.LightningDataModule'>, <class 'NoneType'>]
  Errors:
    - Problem with given class_path 'radar_pyg.data.RadarDataModule':
        Parser key "nuscenes.filters":
          Expected a typing.Literal['default', 'none']. Got value: all
    - Expected a <class 'NoneType'>
  Given value type: <class 'jsonargparse._util.NestedArg'>
  Given value: NestedArg(key='nuscenes.filters', val='all')"""


@pytest.mark.parametrize(
    "message, args, keys, expected",
    [
        (
            JSONARGPARSE_NOT_ACCEPTED,
            ["--data.init_args.num_pointz", "5"],
            [],
            "--data.init_args.num_pointz 5: option 'num_pointz' is not accepted by radar_pyg.data.RadarDataModule; "
            "did you mean 'num_points'?",
        ),
        (  # a Literal's choices, not the Union's last alternative (NoneType)
            JSONARGPARSE_LITERAL,
            ["--data.init_args.nuscenes.filters", "all"],
            [],
            "--data.init_args.nuscenes.filters all: expected one of 'default', 'none' (radar_pyg.data.RadarDataModule)",
        ),
        (
            "unrecognized arguments: --trainer.max_epoch 3",
            [],
            ["trainer.max_epochs", "trainer.min_epochs"],
            "--trainer.max_epoch 3: unknown option 'trainer.max_epoch'; did you mean 'trainer.max_epochs'?",
        ),
        (
            "Group 'trainer' does not accept option 'max_epoch'",
            [],
            ["trainer.max_epochs"],
            "Group 'trainer' does not accept option 'max_epoch' (from a config file); "
            "did you mean the key 'trainer.max_epochs'?",
        ),
        (
            "Parser key \"trainer.max_epochs\":\n  Expected a <class 'int'>\n  Given value: abc",
            [],
            [],
            "--trainer.max_epochs abc: expected an int; --help shows the option's type",
        ),
        (
            "Parser key \"config\": File does not exist: '/x/nowhere.yaml'",
            ["fit", "--config", "nowhere.yaml"],
            [],
            "--config nowhere.yaml: File does not exist: '/x/nowhere.yaml'",
        ),
        (
            'Parser key "model.model":\n\n  - Expected a path but radar_pyg.nn.NoNet either not accessible or invalid\n'
            "  - Problem with given class_path 'radar_pyg.nn.NoNet':\n"
            "    module 'radar_pyg.nn' has no attribute 'NoNet'",
            ["--model.model", "radar_pyg.nn.NoNet"],
            [],
            "--model.model radar_pyg.nn.NoNet: module 'radar_pyg.nn' has no attribute 'NoNet'",
        ),
    ],
)
def test_parse_error_line(message, args, keys, expected):
    assert parse_error_line(message, args, keys) == expected


def test_value_error_line_names_the_key_that_set_the_value():
    config = {"data": {"class_path": "X", "init_args": {"num_points": -5, "features": "thesiss", "seed": 0}}}
    assert (
        value_error_line("RadarDataModule: num_points must be an integer >= 1, got -5", config)
        == "RadarDataModule: num_points must be an integer >= 1, got -5 (set by --data.init_args.num_points -5)"
    )
    assert value_error_line("unknown preset 'thesiss'", config).endswith("(set by --data.init_args.features thesiss)")
    assert value_error_line("something\nelse", config) == "something else"


def classifier_with_cosine(t_max=None):
    from radar_pyg.lit import CosineAnnealingLR, PointClassifier

    return PointClassifier(
        torch.nn.Linear(2, 3),
        num_classes=3,
        loss="ce",
        optimizer=lambda p: torch.optim.Adam(p, lr=1e-3),
        lr_scheduler=lambda opt: CosineAnnealingLR(opt, T_max=t_max),
    )


@pytest.mark.parametrize("t_max, max_epochs, expected", [(None, 7, 7), (None, 12, 12), (3, 7, 3)])
def test_cosine_schedule_length_follows_max_epochs_unless_given(t_max, max_epochs, expected):
    module = classifier_with_cosine(t_max)
    module.trainer = Trainer(
        max_epochs=max_epochs,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
    )
    scheduler = module.configure_optimizers()["lr_scheduler"]["scheduler"]
    assert scheduler.T_max == expected
    reference_optimizer = torch.optim.Adam([torch.nn.Parameter(torch.zeros(1))], lr=1e-3)
    reference = torch.optim.lr_scheduler.CosineAnnealingLR(reference_optimizer, T_max=expected)
    for _ in range(expected):  # the same learning rates as torch's scheduler of that length
        for stepped in (scheduler.optimizer, reference_optimizer):
            stepped.step()  # an epoch's steps before the schedule's, as in training (no warning)
        scheduler.step()
        reference.step()
        assert scheduler.get_last_lr() == pytest.approx(reference.get_last_lr())


def test_cosine_schedule_without_max_epochs_is_an_error():
    module = classifier_with_cosine()
    module.trainer = Trainer(max_epochs=-1, max_steps=10, logger=False, enable_checkpointing=False)
    with pytest.raises(ValueError, match="T_max=None follows trainer.max_epochs, which is -1"):
        module.configure_optimizers()
    from radar_pyg.lit import CosineAnnealingLR

    with pytest.raises(ValueError, match="T_max must be a positive integer"):
        CosineAnnealingLR(torch.optim.Adam([torch.nn.Parameter(torch.zeros(1))]), T_max=0)


def test_run_csv_logger_appends_and_trims(tmp_path):
    logger = RunCSVLogger(str(tmp_path / "x" / "v"))
    for epoch in range(3):
        logger.log_metrics({"epoch": epoch, "a": float(epoch)}, step=epoch)
    logger.save()
    again = RunCSVLogger(str(tmp_path / "x" / "v"))  # a resumed run
    assert again.drop_epochs_from(2) == 1
    again.log_metrics({"epoch": 2, "a": 20.0, "b": 1.0}, step=2)
    again.save()
    rows = read_csv(tmp_path / "x" / "v" / "metrics.csv")
    assert [(r["epoch"], r["a"], r["b"]) for r in rows] == [("0", "0.0", ""), ("1", "1.0", ""), ("2", "20.0", "1.0")]


def test_window_detection_positions_covers_kept_repeated_and_dropped():
    from torch_geometric.data import Data

    window = Data(
        pos=torch.tensor([[1.0, 2.0, 0], [3.0, 4.0, 0], [1.0, 2.0, 0]]),
        score_mask=torch.tensor([True, True, False]),
        det_index=torch.tensor([2, 0, 2]),
        dropped_pos=torch.tensor([[5.0, 6.0, 0]]),
        dropped_det_index=torch.tensor([1]),
        num_detections=3,
    )
    assert window_detection_positions(window).tolist() == [[3.0, 4.0], [5.0, 6.0], [1.0, 2.0]]
