"""A per-class operating point chosen on the validation drives, against the STATIC threshold.

For a trained checkpoint: the per-detection class probabilities p of the validation and test
splits (every detection once, :func:`radar_pyg.lit.metrics.every_detection_once`), then the
decision ``argmax_c (log p_c + b_c)`` with one offset b_c per class, chosen on validation by
coordinate ascent (``--rounds`` rounds over b_c in -4 ... 4, step 0.25, from b = 0), scored on
test beside the argmax and the STATIC threshold of
:func:`radar_pyg.lit.operating_point.choose_static_threshold` (docs/learning.md).

    python benchmarks/class_offsets.py --config experiments/radar_dgcnn.yaml --ckpt_path RUN/checkpoints/last.ckpt
"""

from __future__ import annotations

import argparse

import torch

from radar_pyg.lit.operating_point import choose_static_threshold, macro_f1, static_decision
from radar_pyg.run.cli import RadarCLI

GRID = [x / 4 for x in range(-16, 17)]


def split_probs(model, loader) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-detection probabilities and targets of a split (the mean over the config's
    ``eval_draws``, :meth:`radar_pyg.lit.PointClassifier.score`)."""
    probs, target = [], []
    with torch.no_grad():
        for batch in loader:
            scored = model.score(batch)
            probs.append(scored.probs)
            target.append(scored.target)
    return torch.cat(probs), torch.cat(target)


def choose_offsets(logp: torch.Tensor, target: torch.Tensor, rounds: int) -> tuple[torch.Tensor, float]:
    """Coordinate ascent of F1-macro over the per-class offsets (ties keep the earlier value)."""
    c = logp.size(1)
    b = torch.zeros(c)
    best = macro_f1((logp + b).argmax(1), target, c)
    for _ in range(rounds):
        for k in range(c):
            for g in GRID:
                trial = b.clone()
                trial[k] = g
                f1 = macro_f1((logp + trial).argmax(1), target, c)
                if f1 > best + 1e-9:
                    best, b = f1, trial
    return b, best


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--ckpt_path", required=True)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    cli = RadarCLI(args=["--config", args.config], run=False)
    model, dm = cli.model, cli.datamodule
    model.load_state_dict(torch.load(args.ckpt_path, map_location="cpu", weights_only=False)["state_dict"])
    model.eval()
    dm.setup("fit")
    dm.setup("test")
    pv, yv = split_probs(model, dm.val_dataloader())
    pt, yt = split_probs(model, dm.test_dataloader())
    c, s = pv.size(1), dm.static_class
    t, _ = choose_static_threshold(pv, yv, s)
    b, val_f1 = choose_offsets(pv.clamp_min(1e-12).log(), yv, args.rounds)
    test_f1 = macro_f1((pt.clamp_min(1e-12).log() + b).argmax(1), yt, c)
    print(f"test F1-macro: argmax {macro_f1(pt.argmax(1), yt, c):.4f}")
    print(f"  STATIC threshold t={t}: {macro_f1(static_decision(pt, s, t), yt, c):.4f}")
    print(f"  per-class offsets {[round(float(x), 2) for x in b]}: val {val_f1:.4f}, test {test_f1:.4f}")


if __name__ == "__main__":
    main()
