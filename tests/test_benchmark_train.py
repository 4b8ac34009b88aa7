"""benchmarks/train.py on the CLI tests' tiny config: the step costs it reports, and the
profiler table of ``--profile``."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
train = importlib.import_module("train")


def test_step_costs_and_the_profile_of_the_training_steps(tiny, cli_env, capsys):
    result = train.main(["--steps", "2", "--profile", "6", "--config", tiny["config"]])
    out = capsys.readouterr()
    assert result["train_num_points"] == result["num_points"] == 128 and result["batch_size"] == 2
    for key in ("train_s_per_step", "loop_s_per_step", "eval_s_per_step", "estimated_fit_s"):
        assert result[key] > 0, key
    assert result["windows"]["train"] > 0 and result["epochs"] == 2
    assert '"train_s_per_step"' in out.out  # the JSON object on stdout
    table = out.err[out.err.index("2 training steps under torch.profiler:") :]
    assert "Self CPU" in table and "Input Shapes" in table and "aten::" in table
