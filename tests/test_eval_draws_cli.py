"""benchmarks/eval_draws.py: bad arguments are one-line errors before anything is built."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
eval_draws = importlib.import_module("eval_draws")


def test_a_missing_checkpoint_and_zero_draws_are_one_line_errors(tmp_path):
    config = str(Path(__file__).resolve().parents[1] / "experiments" / "radar_dgcnn.yaml")
    missing = tmp_path / "last.ckpt"
    with pytest.raises(SystemExit, match=r"--ckpt_path .*last\.ckpt is not a file; give a run.s checkpoints/"):
        eval_draws.main(["--config", config, "--ckpt_path", str(missing)])
    missing.write_bytes(b"")
    with pytest.raises(SystemExit, match=r"^eval_draws: --draws 0 must be >= 1$"):
        eval_draws.main(["--config", config, "--ckpt_path", str(missing), "--draws", "0"])
