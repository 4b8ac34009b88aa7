"""What a checkpoint calls the kept test detections of each class, by their Doppler speed.

For every kept, scored test detection (``score_mask``; the dropped ones take their nearest
kept point's class and have no Doppler in the batch), the predicted class at the
checkpoint's STATIC threshold (:func:`radar_pyg.lit.operating_point.decide`, the
``static_threshold`` the fit's last validation stored, one per Doppler band with the config's
``static_speed_bands``; argmax where none), binned by
``|vr_compensated|`` (m/s, ego-motion compensated radial velocity). Each row: true class,
speed bin, count, and the share called each class (docs/learning.md). One selection of each
window (``eval_draws`` 1 whatever the config says: "kept" is a property of one selection).

    python benchmarks/calls_by_speed.py --config experiments/radar_dgcnn.yaml --ckpt_path RUN/checkpoints/last.ckpt
"""

from __future__ import annotations

import argparse

import torch

from radar_pyg.lit.operating_point import decide
from radar_pyg.run.cli import RadarCLI

EDGES = (0.0, 0.2, 0.5, 1.0, 2.0, float("inf"))


def kept_calls(model, loader, static: int, t, edges=None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(true, predicted, |vr_compensated|)`` of every kept, scored detection (``t``: one
    threshold, or one per band of ``edges``, :func:`radar_pyg.lit.operating_point.decide`)."""
    ys, ps, vs = [], [], []
    with torch.no_grad():
        for batch in loader:
            if getattr(batch, "vr_compensated", None) is None:
                raise SystemExit(
                    "calls_by_speed: the test windows carry no vr_compensated (a RadarScenes-format field); "
                    "give a config whose data is RadarScenes-format, e.g. experiments/radar_dgcnn.yaml"
                )
            keep = batch.score_mask
            pred = decide(model(batch).softmax(1), static, t, batch.vr_compensated, edges)
            ys.append(batch.y[keep])
            ps.append(pred[keep])
            vs.append(batch.vr_compensated[keep].abs())
    return torch.cat(ys), torch.cat(ps), torch.cat(vs)


def table(y, pred, speed, names) -> list[str]:
    """Markdown rows: class, speed bin, count, share called each class."""
    rows = ["| true class | abs(vr) m/s | kept | " + " | ".join(f"-> {n}" for n in names) + " |"]
    rows.append("|---" * (3 + len(names)) + "|")
    for c, name in enumerate(names):
        for lo, hi in zip(EDGES[:-1], EDGES[1:]):
            sel = (y == c) & (speed >= lo) & (speed < hi)
            n = int(sel.sum())
            if n:
                share = torch.bincount(pred[sel], minlength=len(names)).double() / n
                rows.append(
                    f"| {name} | {lo:g}-{hi:g} | {n} | " + " | ".join(f"{s:.3f}" for s in share.tolist()) + " |"
                )
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--ckpt_path", required=True)
    args = ap.parse_args(argv)
    cli = RadarCLI(args=["--config", args.config, "--data.init_args.eval_draws", "1"], run=False)
    model, dm = cli.model, cli.datamodule
    ckpt = torch.load(args.ckpt_path, map_location="cpu", weights_only=False)
    model.load_state_dict(ckpt["state_dict"])
    model.eval()
    dm.setup("test")
    t = ckpt.get("static_threshold")
    edges = model.hparams.get("static_speed_bands")
    y, pred, speed = kept_calls(model, dm.test_dataloader(), dm.static_class, t, edges)
    print(f"STATIC threshold t = {t}")
    print("\n".join(table(y, pred, speed, dm.class_names)))


if __name__ == "__main__":
    main()
