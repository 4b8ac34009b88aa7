"""Mixed precision (Lightning's ``trainer.precision: bf16-mixed``, CPU autocast to bfloat16).

The fused parts run in the weights' float32 under autocast: the EdgeConvs
(:func:`radar_pyg.nn.blocks._fused_edge_conv`: its a_i + b_j cancels to the offsets, its edge
statistics need sparse products, which have no bfloat16 kernel), the Feature Fusion Blocks
(:class:`radar_pyg.nn.FeatureFusionBlock`: its fused filter cancels to the local coordinates)
Point-GNN's fused max (:class:`radar_pyg.nn.pointgnn.PointGNNLayer`) and RadGT's feature
alignment product (:class:`radar_pyg.nn.radgt.FeatureAlignmentBlock`); the other linear
layers run in bfloat16. Checked against the same model in float32 (every point-wise model's
evaluation; the training step where it follows float32 closely), and by a whole fit.
"""

from __future__ import annotations

import copy
import math

import pytest
import torch
import torch.nn.functional as F

from fixtures_cli import expected_detections, fit
from fixtures_models import IN, TINY_RADGT, C, one_torch_thread, windows  # noqa: F401  (fixture: one torch thread)
from radar_pyg.nn import DGCNN, PointNet2, PointNGCNN, RadarPointGNN, RadGT

MODELS = {  # name -> (model, its training step checked against float32: decisions and gradient direction)
    "dgcnn_radius_offset_norm": (
        lambda: DGCNN(IN, C, k=8, conv_channels=(16, 16), head_channels=(32,), dropout=0.0, offset_norm=True),
        True,
    ),
    "dgcnn_knn": (
        lambda: DGCNN(IN, C, k=8, conv_channels=(16, 16), head_channels=(32,), dropout=0.0, first_graph="knn"),
        True,
    ),
    "radar_pointgnn": (
        lambda: RadarPointGNN(
            IN, C, point_channels=(8, 16), state_channels=(16, 16), edge_channels=(12, 20), offset_channels=(8,)
        ),
        True,
    ),
    "radgt_no_gfsm": (lambda: RadGT(IN, C, gfsm=False, **TINY_RADGT), True),
    # training under bf16 deviates more here (gradient cosine 0.78-0.99 on these tiny models);
    # running any one of their modules in float32 does not lift it to 0.99 (bfloat16's rounding
    # spread over all their layers, no single cancelling part): their evaluation is checked
    "radgt": (lambda: RadGT(IN, C, **TINY_RADGT), False),
    "radgt_no_tsm": (lambda: RadGT(IN, C, tsm=False, **TINY_RADGT), False),
    "pointngcnn": (lambda: PointNGCNN(IN, C, conv_channels=(8, 8, 12), head_channels=(16, 12), dropout=0.0), False),
    "pointnet2": (lambda: PointNet2(IN, C, dropout=0.0), False),
}


def _step(model, batch, autocast: bool):
    torch.manual_seed(1)  # the same random draws in both runs (PointNet++'s sampling starts)
    model.zero_grad()
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
        logits = model(batch)
        loss = F.cross_entropy(logits.float(), batch.y)
    loss.backward()
    grads = torch.cat([p.grad.flatten() for p in model.parameters() if p.grad is not None])
    return logits.float().detach(), grads


@pytest.mark.parametrize("name", sorted(MODELS))
def test_training_step_under_bf16_autocast_follows_float32(name):
    make, check_training = MODELS[name]
    torch.manual_seed(0)
    model = make().train()
    reference = copy.deepcopy(model)
    batch = windows([60, 45], seed=3)
    logits, grads = _step(model, batch, autocast=True)
    ref_logits, ref_grads = _step(reference, batch, autocast=False)
    assert torch.isfinite(logits).all() and torch.isfinite(grads).all()
    assert all(p.dtype == torch.float32 for p in model.parameters())  # master weights stay float32
    if check_training:
        # the same decisions and gradient direction; EdgeConv itself in bfloat16 gave 0.92-0.97 of
        # the decisions and a cosine of 0.93-0.98 (its offsets lost to cancellation), and no
        # backward at all before that
        assert (logits.argmax(1) == ref_logits.argmax(1)).float().mean() >= 0.95
        assert F.cosine_similarity(grads, ref_grads, dim=0) > 0.99
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        evaluated = model.eval()(batch).float()
    reference_eval = reference.eval()(batch)
    assert (evaluated - reference_eval).abs().max() <= 0.05 * reference_eval.abs().max()


def test_feature_alignment_keeps_the_float32_features_under_autocast():
    """RadGT's FAB starts as the identity (A_b = I): under bf16 autocast its output is still the
    float32 input bit for bit, not the input rounded to bfloat16's three digits, which the
    Feature Fusion Blocks' graph filters would take neighbour differences of."""
    torch.manual_seed(0)
    model = RadGT(IN, C, **TINY_RADGT).train()
    batch = windows([60, 45], seed=3)
    x = batch.x.float() * 37.0 + 0.123  # digits bfloat16 does not hold
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = model.fab(x, batch.batch, 2, batch.edge_index, None, True)
    assert out.dtype == torch.float32 and torch.equal(out, x)
    assert not torch.equal(x.bfloat16().float(), x)  # what the product in bfloat16 gave


def test_fit_with_bf16_mixed_precision_scores_every_detection(tiny):
    cli = fit(tiny, "bf16", "--trainer.precision", "bf16-mixed", "--trainer.max_epochs", "1")
    assert cli.trainer.precision == "bf16-mixed"
    assert cli.results["num_detections"] == expected_detections(tiny)
    assert 0.0 <= cli.results["test"]["f1_macro"] <= 1.0 and math.isfinite(cli.results["test"]["f1_macro"])
