"""``RadarCLI``: the one LightningCLI behind ``python -m radar_pyg.{fit,validate,test,predict}``.

Configuration (YAML ``--config`` files and command-line overrides, jsonargparse):

* ``model``: :class:`radar_pyg.lit.PointClassifier`; its ``model`` is any network
  (``class_path`` / ``init_args``, e.g. :class:`radar_pyg.nn.DGCNN`); a scheduler with
  ``T_max`` null (:class:`radar_pyg.lit.schedules.CosineAnnealingLR`) follows ``trainer.max_epochs``.
* ``data``: a LightningDataModule (``class_path`` / ``init_args``), by default
  :class:`radar_pyg.data.RadarDataModule`. Linked on instantiation:
  ``data.num_features -> model.model.init_args.in_channels``,
  ``data.num_classes -> model.num_classes`` and ``model.model.init_args.num_classes``,
  ``data.class_names -> model.class_names``.
* ``trainer``: every Lightning ``Trainer`` argument (``accelerator`` defaults to ``auto``).
* ``checkpoint``: the run's ``ModelCheckpoint`` of the best epoch (by ``val/f1_macro``);
  ``checkpoints/last.ckpt`` is written after every epoch besides.
* ``run``: ``root`` (``runs``), ``name`` (default: the config file's name), ``version``
  (default: a timestamp), ``test_after_fit`` (true), ``test_checkpoint`` (``best``: the
  best-by-val checkpoint, or ``last``), ``bev_window`` (``SEQUENCE:INDEX``),
  ``threads`` (torch CPU threads; null: torch's default).
* ``seed_everything`` (default 0): seeds Python, numpy, torch and the loader workers.

The run folder (:mod:`radar_pyg.run.run_dir`) ``<run.root>/<run.name>/<run.version>/`` holds
``checkpoints/``, ``metrics.csv``, ``config.yaml``, ``hparams.yaml``, ``tensorboard/`` (if
tensorboard is importable) and, after a test, the reports of :mod:`radar_pyg.reports`
(:class:`radar_pyg.run.test_reports.TestReports`); predict writes ``predictions.csv``
(:class:`radar_pyg.run.writers.PredictionsWriter`). ``fit`` trains, then tests the best
(or the last, ``run.test_checkpoint``) checkpoint on one device. Evaluation always runs on
one device, so every test detection is scored exactly once. A wrong key or value is one
``error:`` line (exit status 2); every run ends by printing its folder and its elapsed time.
"""

from __future__ import annotations

import os
import sys
import time
from argparse import ArgumentError
from pathlib import Path
from typing import Any, Literal, Optional

import torch
from lightning.pytorch import LightningDataModule, Trainer
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.cli import LightningArgumentParser, LightningCLI

from radar_pyg.lit import PointClassifier
from radar_pyg.run.config_errors import parse_error_line, value_error_line
from radar_pyg.run.console import fail, format_elapsed, say
from radar_pyg.run.csv_logger import RunCSVLogger
from radar_pyg.run.resume import TrimMetricsOnResume
from radar_pyg.run.run_dir import (
    RUN_DIR_ENV,
    RunFolderError,
    claim_run_dir,
    experiment_name,
    plan_run,
    release_run_dir,
)
from radar_pyg.run.test_reports import TestReports, print_scores
from radar_pyg.run.writers import PredictionsWriter

CHECKPOINT_DEFAULTS = {
    "checkpoint.monitor": "val/f1_macro",
    "checkpoint.mode": "max",
    "checkpoint.save_top_k": 1,
    "checkpoint.save_last": False,  # last.ckpt: a second ModelCheckpoint, every epoch (instantiate_trainer)
    "checkpoint.filename": "best-epoch{epoch:03d}-f1{val/f1_macro:.4f}",
    "checkpoint.auto_insert_metric_name": False,
}


def _section(config: Any, subcommand: Optional[str]) -> Any:
    """The configuration of ``subcommand`` (the whole one when there is none)."""
    return config[subcommand] if subcommand else config


class RadarCLI(LightningCLI):
    """LightningCLI of radar_pyg (see the module docstring for the options and the run folder).

    ``RadarCLI(args=["fit", "--config", "experiments/radar_dgcnn.yaml"])`` runs in-process;
    ``RadarCLI(args=["--config", ...], run=False)`` only builds ``model``, ``datamodule`` and
    ``trainer`` (no run folder); other ``LightningCLI`` keyword arguments pass through. After
    a run, ``run_dir`` is the run folder and ``results`` the results.json document (after a
    test).
    """

    def __init__(self, args: Any = None, run: bool = True, **kwargs: Any) -> None:
        self.started = time.monotonic()
        self.run_dir: Optional[str] = None
        self.experiment: Optional[str] = None
        self.reports: Optional[TestReports] = None
        self._parsers: list[LightningArgumentParser] = []
        self._args = list(sys.argv[1:] if args is None else args) if not isinstance(args, dict) else []
        kwargs.setdefault("model_class", PointClassifier)
        kwargs.setdefault("datamodule_class", LightningDataModule)
        kwargs.setdefault("subclass_mode_data", True)
        kwargs.setdefault("seed_everything_default", 0)
        kwargs.setdefault("auto_configure_optimizers", False)  # PointClassifier takes the optimizer
        kwargs.setdefault("save_config_kwargs", {"overwrite": True})
        # no abbreviations (--trainer.max_epoch is an error); errors raise, parse_arguments reports them
        kwargs.setdefault("parser_kwargs", {"allow_abbrev": False, "exit_on_error": False})
        self._exported_run_dir = False
        try:
            super().__init__(args=args, run=run, **kwargs)
        finally:
            if self._exported_run_dir:  # the run is over: a later run in this process is a new one
                os.environ.pop(RUN_DIR_ENV, None)

    @property
    def results(self) -> Optional[dict]:
        """The results.json document of this run's test, or None."""
        return self.reports.results if self.reports is not None else None

    # ------------------------------------------------------------------ parser
    def init_parser(self, **kwargs: Any) -> LightningArgumentParser:
        parser = super().init_parser(**kwargs)
        self._parsers.append(parser)  # the main parser, then one per subcommand (in subcommands() order)
        return parser

    def add_arguments_to_parser(self, parser: LightningArgumentParser) -> None:
        parser.set_defaults({"data": {"class_path": "radar_pyg.data.RadarDataModule"}})
        parser.add_lightning_class_args(ModelCheckpoint, "checkpoint")
        parser.set_defaults(CHECKPOINT_DEFAULTS)
        parser.add_argument("--run.root", type=str, default="runs", help="folder holding all run folders")
        parser.add_argument(
            "--run.name",
            type=Optional[str],
            default=None,
            help="experiment name, the run folder's parent (default: the config file's name)",
        )
        parser.add_argument(
            "--run.version",
            type=Optional[str],
            default=None,
            help="run folder name (default: a timestamp; give it to launch DDP with torchrun)",
        )
        parser.add_argument(
            "--run.test_after_fit",
            type=bool,
            default=True,
            help="after fit, test the best checkpoint and write the reports",
        )
        parser.add_argument(
            "--run.test_checkpoint",
            type=Literal["best", "last"],
            default="best",
            help="the checkpoint tested after fit: the best by val/f1_macro, or the last epoch's",
        )
        parser.add_argument(
            "--run.bev_window",
            type=Optional[str],
            default=None,
            help="test window of bev.png as SEQUENCE:INDEX (default: most non-static detections)",
        )
        parser.add_argument(
            "--run.threads",
            type=Optional[int],
            default=None,
            help="torch CPU threads (null: torch's default); 1 is fastest on a busy CPU",
        )
        parser.link_arguments("data.num_features", "model.model.init_args.in_channels", apply_on="instantiate")
        parser.link_arguments("data.num_classes", "model.model.init_args.num_classes", apply_on="instantiate")
        parser.link_arguments("data.num_classes", "model.num_classes", apply_on="instantiate")
        parser.link_arguments("data.class_names", "model.class_names", apply_on="instantiate")

    def _valid_keys(self) -> list[str]:
        """The dotted keys the command's (sub)parser accepts, for the nearest-key hint."""
        names = list(self.subcommands())
        sub = self._args[0] if self._args and self._args[0] in names else None
        index = names.index(sub) + 1 if sub and len(self._parsers) > len(names) else 0
        try:
            return list(self._parsers[index].get_defaults().keys())
        except Exception:  # a hint only: no hint rather than a second error
            return []

    def parse_arguments(self, parser: LightningArgumentParser, args: Any) -> None:
        """Parse; a wrong key or value is one ``error:`` line naming it and the fix (exit status 2)."""
        try:
            super().parse_arguments(parser, args)
        except ArgumentError as error:
            fail(parse_error_line(str(error), self._args, self._valid_keys()))

    # ------------------------------------------------------------------ run folder
    def before_instantiate_classes(self) -> None:
        sub = self.subcommand
        cfg = _section(self.config, sub)
        if cfg.run.threads is not None:
            if cfg.run.threads < 1:
                fail(f"--run.threads {cfg.run.threads}: must be >= 1 (or null for torch's default)")
            torch.set_num_threads(cfg.run.threads)
            os.environ["OMP_NUM_THREADS"] = str(cfg.run.threads)  # processes started from here
        if sub is None:  # RadarCLI(run=False): classes only, no run folder
            return
        inner = cfg.model.get("model") if hasattr(cfg.model, "get") else None
        name = experiment_name(
            cfg.run.name,
            [str(c) for c in (cfg.get("config") or [])],
            getattr(inner, "class_path", None) if inner is not None else None,
        )
        inherited = os.environ.get(RUN_DIR_ENV) if "LOCAL_RANK" in os.environ else None  # a DDP worker
        try:
            plan = plan_run(sub, cfg.run.root, name, cfg.run.version, cfg.get("ckpt_path"), inherited)
        except RunFolderError as error:
            fail(str(error))
        if plan.note:
            say(plan.note)
        run_dir = plan.run_dir
        if inherited is None and plan.stamp is not None:  # a new folder: made now, atomically, so
            run_dir = claim_run_dir(plan)  # two runs started in the same second never share one
            self._claimed_run_dir = run_dir  # (a given or resumed folder is made with the trainer)
        if cfg.get("ckpt_path"):
            cfg.ckpt_path = plan.ckpt_path
        if cfg.checkpoint.dirpath is None:
            cfg.checkpoint.dirpath = os.path.join(run_dir, "checkpoints")
        if inherited is None:
            os.environ[RUN_DIR_ENV] = run_dir  # inherited by the DDP workers Lightning launches
            self._exported_run_dir = True
        self.run_dir, self.experiment = run_dir, plan.experiment
        self.reports = TestReports(run_dir, plan.experiment, sub, cfg.run.bev_window)

    def instantiate_classes(self) -> None:
        """Instantiate data, model and trainer; a bad argument value is a one-line ``error:`` (exit 2).
        A new run folder made for this command is removed again if that fails before it holds anything."""
        try:
            super().instantiate_classes()
        except BaseException as error:
            if getattr(self, "_claimed_run_dir", None):
                release_run_dir(self._claimed_run_dir)
            if not isinstance(error, ValueError):
                raise
            cause, chain = error, error  # jsonargparse wraps the class's own ValueError: report that one
            while chain is not None:
                if isinstance(chain, ValueError):
                    cause = chain
                chain = chain.__cause__ or chain.__context__
            fail(value_error_line(str(cause), _section(self.config, self.subcommand).as_dict()))

    # ------------------------------------------------------------------ trainer
    def instantiate_trainer(self, **kwargs: Any) -> Trainer:
        if self.subcommand is None:  # RadarCLI(run=False): a plain trainer, no run folder
            return super().instantiate_trainer(**kwargs)
        config = _section(self.config_init, self.subcommand)
        trainer_config = config.get("trainer") or {}
        kwargs.setdefault("logger", self._loggers(trainer_config.get("logger")))
        kwargs.setdefault("default_root_dir", trainer_config.get("default_root_dir") or self.run_dir)
        if self.subcommand != "fit":
            asked = (trainer_config.get("devices"), trainer_config.get("num_nodes"))
            if asked not in (("auto", 1), (1, 1), ("1", 1)):
                say(
                    f"{self.subcommand} runs on one device so every detection is scored once "
                    f"(trainer.devices={asked[0]}, num_nodes={asked[1]} ignored)"
                )
            kwargs.update(devices=1, num_nodes=1, strategy="auto")
        trainer = super().instantiate_trainer(**kwargs)  # a bad trainer option fails here, before the folder
        os.makedirs(self.run_dir, exist_ok=True)
        ckpt = config.get("ckpt_path")
        say(f"run folder: {self.run_dir}" + (f" (checkpoint {ckpt})" if ckpt else ""))
        ours = [TrimMetricsOnResume(), self.reports]
        if self.subcommand == "predict":
            ours.append(PredictionsWriter(os.path.join(self.run_dir, "predictions.csv")))
        trainer.callbacks[:0] = ours  # checkpoints stay last
        if self.subcommand == "fit" and trainer_config.get("enable_checkpointing") is not False:
            # Lightning >= 2.6 writes save_last's last.ckpt only when the top-k improved; resuming
            # needs the true last epoch, so a second checkpoint writes last.ckpt every epoch.
            trainer.callbacks.append(
                ModelCheckpoint(
                    dirpath=config.checkpoint.dirpath,
                    filename="last",
                    monitor=None,
                    save_top_k=1,
                    enable_version_counter=False,
                    save_on_train_epoch_end=True,  # every epoch, also when validation runs less often
                )
            )
        return trainer

    def _loggers(self, configured: Any):
        if configured is False:
            return False
        run = Path(self.run_dir)
        loggers: list = [RunCSVLogger(str(run))]
        try:
            import tensorboard  # noqa: F401
            from lightning.pytorch.loggers import TensorBoardLogger

            loggers.append(TensorBoardLogger(save_dir=str(run), name="tensorboard", version=""))
        except ImportError:
            pass
        if configured not in (None, True):
            loggers += list(configured) if isinstance(configured, (list, tuple)) else [configured]
        return loggers

    def _single_device_trainer(self, trainer: Trainer) -> Trainer:
        device = trainer.strategy.root_device
        return Trainer(
            accelerator="gpu" if device.type == "cuda" else device.type,
            devices=[device.index or 0] if device.type == "cuda" else 1,
            precision=trainer.precision,
            logger=trainer.loggers,
            callbacks=[self.reports],
            default_root_dir=trainer.default_root_dir,
            limit_test_batches=trainer.limit_test_batches,
            enable_progress_bar=trainer.progress_bar_callback is not None,
        )

    # ------------------------------------------------------------------ after each subcommand
    def _finish(self) -> None:
        if self.results is not None:  # after Lightning's own table of the test metrics
            print_scores(self.results)
        say(f"run folder: {self.run_dir}")
        say(f"elapsed: {format_elapsed(time.monotonic() - self.started)}")

    def after_fit(self) -> None:
        """Test the best (or last: ``run.test_checkpoint``) checkpoint on one device
        (``run.test_after_fit``); the reports are written then."""
        cfg = self.config[self.subcommand]
        checkpoint = self.config_init[self.subcommand]["checkpoint"]  # the best-epoch ModelCheckpoint
        best = checkpoint.best_model_path or checkpoint.last_model_path
        score = checkpoint.best_model_score
        if cfg.run.test_checkpoint == "last":
            last = [cb for cb in self.trainer.checkpoint_callbacks if cb.filename == "last" and cb.best_model_path]
            if not last:
                raise RuntimeError(
                    "run.test_checkpoint=last: fit wrote no last.ckpt; check trainer.enable_checkpointing"
                )
            best, score = last[0].best_model_path, None
        if not cfg.run.test_after_fit:
            say(f"fit done; best checkpoint {best}")
            self._finish()
            return
        trainer = self.trainer
        if trainer.world_size > 1:  # test on one device: every detection scored exactly once
            trainer.strategy.barrier()
            if torch.distributed.is_available() and torch.distributed.is_initialized():
                torch.distributed.destroy_process_group()
            if not trainer.is_global_zero:
                return
            trainer = self._single_device_trainer(trainer)
        if not best:
            raise RuntimeError("fit saved no checkpoint to test; check trainer.enable_checkpointing and checkpoint.*")
        self.reports.checkpoint_score = None if score is None else float(score)
        trainer.test(self.model, datamodule=self.datamodule, ckpt_path=best)
        self._finish()

    def after_validate(self) -> None:
        metrics = {k: float(v) for k, v in self.trainer.callback_metrics.items() if k.startswith("val/")}
        say("validation: " + ", ".join(f"{k} {v:.4f}" for k, v in sorted(metrics.items()) if "/f1/" not in k))
        self._finish()

    def after_test(self) -> None:
        self._finish()

    def after_predict(self) -> None:
        self._finish()


def main(subcommand: str, args: Optional[list[str]] = None, **kwargs: Any) -> RadarCLI:
    """Entry point of ``python -m radar_pyg.<subcommand>``: ``RadarCLI([subcommand, *args], **kwargs)``.

    ``args`` defaults to ``sys.argv[1:]``, which DDP worker processes receive unchanged. A
    dataset that cannot be read (missing root, malformed file) is a one-line ``error:``
    (exit status 2).
    """
    import warnings

    from radar_pyg.io.errors import DatasetFormatError

    warnings.filterwarnings("ignore", message="LightningCLI's args parameter is intended")
    try:
        return RadarCLI(args=[subcommand, *(sys.argv[1:] if args is None else args)], **kwargs)
    except DatasetFormatError as error:
        fail(str(error))
