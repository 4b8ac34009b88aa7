"""A fitted checkpoint re-validated and tested with ``eval_draws`` K, by the package's own loops.

What the fit does after its last step, for another K: ``trainer.validate`` (the STATIC
threshold chosen anew on the K-draw validation, where the config's ``operating_point`` is
``val``), then ``trainer.test`` at it; the training does not depend on the draws, so a
checkpoint of a one-draw fit gives the K-draw score of the same run (docs/learning.md,
"Several draws of each evaluation window").

    python benchmarks/eval_draws.py --config experiments/radar_dgcnn.yaml --ckpt_path RUN/checkpoints/last.ckpt \
        --draws 4
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

import torch

from radar_pyg.run.cli import RadarCLI


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--ckpt_path", required=True)
    ap.add_argument("--draws", type=int, default=4, help="eval_draws K (>= 1)")
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    args = ap.parse_args(argv)
    if not Path(args.ckpt_path).is_file():
        raise SystemExit(f"eval_draws: --ckpt_path {args.ckpt_path} is not a file; give a run's checkpoints/last.ckpt")
    if args.draws < 1:
        raise SystemExit(f"eval_draws: --draws {args.draws} must be >= 1")
    if args.threads:
        torch.set_num_threads(args.threads)
    warnings.filterwarnings("ignore", message="LightningCLI's args parameter is intended")
    with tempfile.TemporaryDirectory() as tmp:  # LightningCLI writes its config.yaml into the log dir
        cli = RadarCLI(
            args=["--config", args.config, "--data.init_args.eval_draws", str(args.draws), "--trainer.logger", "false"]
            + ["--trainer.enable_progress_bar", "false", "--trainer.default_root_dir", tmp],
            run=False,
        )
        model, dm, trainer = cli.model, cli.datamodule, cli.trainer
        # Lightning restores the weights; the test then runs at the threshold this validation chose
        val = trainer.validate(model, datamodule=dm, ckpt_path=args.ckpt_path, verbose=False)[0]
        test = trainer.test(model, datamodule=dm, verbose=False)[0]
    per_class = ", ".join(f"{n} {test['test/f1/' + n]:.3f}" for n in dm.class_names)
    print(f"eval_draws {args.draws}: STATIC threshold {model.static_threshold}, val F1-macro {val['val/f1_macro']:.4f}")
    print(f"  test F1-macro {test['test/f1_macro']:.4f}; {per_class}")


if __name__ == "__main__":
    main()
