"""radar_pyg.lit: losses (Eq. 5.5, focal, logit-adjusted), every-detection-once scoring, PointClassifier."""

from __future__ import annotations

import math

import lightning
import pytest
import torch
from torch import nn
from torch_geometric.data import Batch, Data
from torch_geometric.loader import DataLoader

from radar_pyg.lit import (
    PointClassifier,
    PointLoss,
    every_detection_once,
    focal_loss,
    logit_adjusted_cross_entropy,
    weighted_cross_entropy,
)
from radar_pyg.neighbors import radius_graph
from radar_pyg.nn import DGCNN

FOLLOW = ["dropped_pos"]


def trainer(**kw) -> lightning.Trainer:
    args = dict(
        accelerator="cpu",
        devices=1,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
    )
    args.update(kw)
    return lightning.Trainer(**args)


# ----------------------------------------------------------------------------- losses
def test_weighted_cross_entropy_equals_hand_computation():
    logits = torch.tensor([[2.0, 0.0, -1.0], [0.5, 0.5, 0.0], [0.0, 1.0, 3.0]])
    target = torch.tensor([0, 1, 2])
    w = torch.tensor([0.5, 2.0, 1.0])
    terms, norm = 0.0, 0.0
    for row, t in zip(logits.tolist(), target.tolist()):
        log_p = row[t] - math.log(sum(math.exp(v) for v in row))
        terms += -w[t].item() * log_p
        norm += w[t].item()
    expected = terms / norm
    assert weighted_cross_entropy(logits, target, w).item() == pytest.approx(expected, rel=1e-6)
    assert PointLoss("weighted_ce", weight=w)(logits, target).item() == pytest.approx(expected)
    unweighted = weighted_cross_entropy(logits, target, None).item()
    assert unweighted != pytest.approx(expected)


def test_focal_loss_reduces_to_weighted_ce_at_gamma_zero_and_down_weights_easy_points():
    g = torch.Generator().manual_seed(0)
    logits, target = torch.randn(50, 4, generator=g), torch.randint(0, 4, (50,), generator=g)
    w = torch.tensor([1.0, 3.0, 0.5, 2.0])
    assert focal_loss(logits, target, gamma=0.0, alpha=w).item() == pytest.approx(
        weighted_cross_entropy(logits, target, w).item(), rel=1e-6
    )
    assert focal_loss(logits, target, gamma=0.0).item() == pytest.approx(
        torch.nn.functional.cross_entropy(logits, target).item(), rel=1e-6
    )
    # one point, p_t = 0.9: FL = -(0.1)^2 log 0.9
    easy = torch.tensor([[math.log(0.9), math.log(0.1)]])
    assert focal_loss(easy, torch.tensor([0]), gamma=2.0).item() == pytest.approx(-(0.1**2) * math.log(0.9), rel=1e-5)


def test_logit_adjusted_cross_entropy_equals_hand_computation_and_is_ce_at_tau_zero():
    logits = torch.tensor([[2.0, 0.0, -1.0], [0.5, 0.5, 0.0], [0.0, 1.0, 3.0], [1.0, -1.0, 0.0]])
    target = torch.tensor([0, 1, 2, 1])
    counts = torch.tensor([6.0, 3.0, 1.0])  # priors 0.6, 0.3, 0.1
    tau = 0.7
    expected = 0.0
    for row, t in zip(logits.tolist(), target.tolist()):
        z = [v + tau * math.log(c / 10.0) for v, c in zip(row, counts.tolist())]
        expected += -(z[t] - math.log(sum(math.exp(v) for v in z))) / len(target)
    assert logit_adjusted_cross_entropy(logits, target, counts, tau).item() == pytest.approx(expected, rel=1e-6)
    assert PointLoss("logit_adjusted", prior=counts / 10, tau=tau)(logits, target).item() == pytest.approx(expected)
    assert logit_adjusted_cross_entropy(logits, target, counts, 0.0).item() == pytest.approx(
        torch.nn.functional.cross_entropy(logits, target).item(), rel=1e-6
    )


def _minimise(loss, num_classes: int) -> torch.Tensor:
    """The constant logits z [C] that minimise ``loss(z)`` (L-BFGS), as softmax(z)."""
    z = torch.zeros(num_classes, requires_grad=True)
    opt = torch.optim.LBFGS([z], lr=0.5, max_iter=200)

    def closure():
        opt.zero_grad()
        value = loss(z)
        value.backward()
        return value

    opt.step(closure)
    return z.detach().softmax(0)


def test_logit_adjusted_loss_learns_the_balanced_posterior():
    """Menon et al.'s point, on one input whose labels follow the priors: cross-entropy's
    minimiser has softmax(z) = priors, the logit-adjusted one (tau = 1) a uniform softmax(z)."""
    prior = torch.tensor([0.7, 0.2, 0.08, 0.02])
    target = torch.repeat_interleave(torch.arange(4), (prior * 1000).round().long())

    def ce(z):
        return torch.nn.functional.cross_entropy(z.expand(target.numel(), 4), target)

    def adjusted(z):
        return logit_adjusted_cross_entropy(z.expand(target.numel(), 4), target, prior)

    assert _minimise(ce, 4).tolist() == pytest.approx(prior.tolist(), abs=1e-3)
    assert _minimise(adjusted, 4).tolist() == pytest.approx([0.25] * 4, abs=1e-3)


def test_loss_arguments_are_checked():
    with pytest.raises(ValueError, match="class weights"):
        PointLoss("weighted_ce")
    with pytest.raises(ValueError, match="must be one of"):
        PointLoss("hinge")
    with pytest.raises(ValueError, match="one weight per class"):
        weighted_cross_entropy(torch.zeros(2, 3), torch.zeros(2, dtype=torch.long), torch.ones(2))
    with pytest.raises(ValueError, match="class priors"):
        PointLoss("logit_adjusted")
    zeros, target = torch.zeros(2, 3), torch.zeros(2, dtype=torch.long)
    with pytest.raises(ValueError, match="positive sum"):
        logit_adjusted_cross_entropy(zeros, target, torch.tensor([1.0, -1.0, 0.0]))
    with pytest.raises(ValueError, match="tau"):
        logit_adjusted_cross_entropy(zeros, target, torch.ones(3), tau=-1.0)
    # a class of prior 0 (never a target) keeps the loss finite
    assert math.isfinite(logit_adjusted_cross_entropy(zeros, target, torch.tensor([2.0, 1.0, 0.0])).item())
    with pytest.raises(ValueError, match="class_prior"):
        PointClassifier(FixedLogits(), num_classes=3, loss="logit_adjusted", class_prior=[1.0, 2.0])
    with pytest.raises(ValueError, match="logit_tau"):
        PointClassifier(FixedLogits(), num_classes=3, loss="logit_adjusted", logit_tau=-0.5)


# ---------------------------------------------------------------- every detection once
class FixedLogits(nn.Module):
    """A 'model' returning the logits stored on the batch (so predictions are known)."""

    def __init__(self):
        super().__init__()
        self.bias = nn.Parameter(torch.zeros(1))

    def forward(self, data):
        return data.fixed_logits + self.bias


def onehot(classes, c=3):
    return torch.nn.functional.one_hot(torch.tensor(classes), c).float() * 5.0


def scoring_windows() -> list[Data]:
    """Window A: M=4, det 1 repeated, det 3 dropped (nearest kept: det 2).
    Window B: M=3, det 0 repeated, det 2 dropped (nearest kept of B: det 0; a point of A
    lies nearer, so a batch-unaware search would take A's prediction)."""
    a = Data(
        pos=torch.tensor([[0.0, 0, 0], [1, 0, 0], [5, 0, 0], [1, 0, 0]]),
        det_index=torch.tensor([0, 1, 2, 1]),
        score_mask=torch.tensor([True, True, True, False]),
        y=torch.tensor([0, 1, 2, 1]),
        # predictions: det0 -> 0 (right), det1 -> 1 (right), det2 -> 0 (wrong);
        # the repeat of det1 predicts 2: counting it would change the scores
        fixed_logits=onehot([0, 1, 0, 2]),
        num_detections=4,
        dropped_pos=torch.tensor([[5.2, 0.0, 0.0]]),
        dropped_y=torch.tensor([0]),  # predicted 0 via det2 -> right
        dropped_det_index=torch.tensor([3]),
        sequence="sequence_1",
        window=7,
        uuid=["a0", "a1", "a2", "a3"],
    )
    b = Data(
        pos=torch.tensor([[20.0, 0, 0], [30, 0, 0], [20, 0, 0]]),
        det_index=torch.tensor([0, 1, 0]),
        score_mask=torch.tensor([True, True, False]),
        y=torch.tensor([2, 2, 2]),
        fixed_logits=onehot([2, 1, 0]),  # det0 -> 2 right, det1 -> 1 wrong
        num_detections=3,
        dropped_pos=torch.tensor([[6.0, 0.0, 0.0]]),  # nearer to A's det2 than to B's points
        dropped_y=torch.tensor([2]),  # predicted via B's det0 -> 2, right
        dropped_det_index=torch.tensor([2]),
        sequence="sequence_2",
        window=3,
        uuid=["b0", "b1", "b2"],
    )
    return [a, b]


# hand count over the 7 detections (true -> predicted):
# A: 0->0, 1->1, 2->0, 0->0 ; B: 2->2, 2->1, 2->2
# class 0: tp 2, fp 1, fn 0 -> F1 = 4/5 ; class 1: tp 1, fp 1, fn 0 -> 2/3
# class 2: tp 2, fp 0, fn 2 -> 2/3       ; accuracy 5/7
HAND_F1 = [0.8, 2 / 3, 2 / 3]


def test_every_detection_once_on_a_batch_with_repeats_and_dropped_points():
    batch = Batch.from_data_list(scoring_windows(), follow_batch=FOLLOW)
    scored = every_detection_once(batch, batch.fixed_logits)
    assert len(scored) == 7 == int(batch.num_detections.sum())
    assert scored.window.tolist() == [0, 0, 0, 0, 1, 1, 1]
    assert scored.det_index.tolist() == [0, 1, 2, 3, 0, 1, 2]
    assert scored.target.tolist() == [0, 1, 2, 0, 2, 2, 2]
    assert scored.pred.tolist() == [0, 1, 0, 0, 2, 1, 2]


def test_scoring_rejects_repeats_counted_twice_and_missing_detections():
    a, b = scoring_windows()
    twice = a.clone()
    twice.score_mask = torch.ones(4, dtype=torch.bool)
    with pytest.raises(ValueError, match="twice"):
        every_detection_once(
            Batch.from_data_list([twice, b], follow_batch=FOLLOW), torch.cat([a.fixed_logits, b.fixed_logits])
        )
    lost = a.clone()
    lost.dropped_pos, lost.dropped_y = torch.zeros(0, 3), torch.zeros(0, dtype=torch.long)
    lost.dropped_det_index = torch.zeros(0, dtype=torch.long)
    with pytest.raises(ValueError, match="num_detections"):
        every_detection_once(
            Batch.from_data_list([lost, b], follow_batch=FOLLOW), torch.cat([a.fixed_logits, b.fixed_logits])
        )


def test_test_loop_scores_every_detection_once_with_hand_f1():
    module = PointClassifier(FixedLogits(), num_classes=3, class_names=["car", "ped", "static"], loss="ce")
    loader = DataLoader(scoring_windows(), batch_size=2, follow_batch=FOLLOW)
    results = trainer().test(module, dataloaders=loader, verbose=False)[0]
    assert results["test/num_detections"] == 7
    assert results["test/f1_macro"] == pytest.approx(sum(HAND_F1) / 3, abs=1e-6)
    assert results["test/accuracy"] == pytest.approx(5 / 7, abs=1e-6)
    assert results["test/f1/car"] == pytest.approx(0.8, abs=1e-6)
    assert module.test_f1_per_class.tolist() == pytest.approx(HAND_F1, abs=1e-6)
    assert module.test_confusion_matrix.tolist() == [[2, 0, 0], [0, 1, 0], [1, 1, 2]]
    p = module.test_predictions
    assert list(p["sequence"]) == ["sequence_1"] * 4 + ["sequence_2"] * 3
    assert p["window"].tolist() == [7] * 4 + [3] * 3
    assert list(p["uuid"]) == ["a0", "a1", "a2", "a3", "b0", "b1", "b2"]
    assert p["y_true"].tolist() == [0, 1, 2, 0, 2, 2, 2]
    assert p["y_pred"].tolist() == [0, 1, 0, 0, 2, 1, 2]
    # one window per batch gives the same scores (metrics accumulate over the epoch)
    one = DataLoader(scoring_windows(), batch_size=1, follow_batch=FOLLOW)
    again = trainer().test(module, dataloaders=one, verbose=False)[0]
    assert again["test/f1_macro"] == pytest.approx(results["test/f1_macro"], abs=1e-6)
    preds = trainer().predict(module, dataloaders=one)
    assert [len(r["y_pred"]) for r in preds] == [4, 3]
    assert preds[1]["uuid"] == ["b0", "b1", "b2"] and preds[1]["probs"].shape == (3, 3)


# ---------------------------------------------------------------------------- training
def separable_window(seed: int, n: int = 24) -> Data:
    """Class = sign of the first feature; the other features are noise."""
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, 3, generator=g)
    pos = torch.cat([torch.rand(n, 2, generator=g) * 5, torch.zeros(n, 1)], dim=1)
    y = (x[:, 0] > 0).long()
    return Data(
        x=x,
        pos=pos,
        y=y,
        edge_index=radius_graph(pos, r=1.0),
        det_index=torch.arange(n),
        score_mask=torch.ones(n, dtype=torch.bool),
        num_detections=n,
        dropped_pos=torch.zeros(0, 3),
        dropped_y=torch.zeros(0, dtype=torch.long),
        dropped_det_index=torch.zeros(0, dtype=torch.long),
    )


class WeightedData(lightning.LightningDataModule):
    class_weights = [0.7, 1.3]
    class_counts = torch.tensor([300, 100])

    def __init__(self):
        super().__init__()
        self.windows = [separable_window(s) for s in range(8)]

    def train_dataloader(self):
        return DataLoader(self.windows, batch_size=4, shuffle=True, follow_batch=FOLLOW)

    def val_dataloader(self):
        return DataLoader(self.windows[:4], batch_size=4, follow_batch=FOLLOW)


def mean_loss(module: PointClassifier, windows) -> float:
    module.eval()
    with torch.no_grad():
        batch = Batch.from_data_list(windows, follow_batch=FOLLOW)
        return module._loss(module(batch), batch).item()


def test_training_a_tiny_dgcnn_lowers_the_loss_and_reads_datamodule_weights():
    torch.manual_seed(0)
    model = DGCNN(3, 2, k=6, conv_channels=(16, 16), head_channels=(16,), dropout=0.0)
    module = PointClassifier(model, num_classes=2, loss="weighted_ce", optimizer=lambda p: torch.optim.Adam(p, lr=1e-2))
    dm = WeightedData()
    module._build_loss(dm.class_weights)
    before = mean_loss(module, dm.windows)
    module.train()
    module.loss_fn = None  # let setup() take the weights from the datamodule
    fit = trainer(max_steps=30, check_val_every_n_epoch=10_000, num_sanity_val_steps=0)
    fit.fit(module, dm)
    assert module.loss_fn.weight.tolist() == pytest.approx([0.7, 1.3])
    assert module.hparams.class_weights == pytest.approx([0.7, 1.3])
    after = mean_loss(module, dm.windows)
    print(f"weighted CE before {before:.4f} after {after:.4f}")
    assert after < 0.7 * before, (before, after)
    val = fit.validate(module, dm, verbose=False)[0]
    assert val["val/num_detections"] == 96 == module.val_confusion_matrix.sum()
    assert val["val/f1_macro"] > 0.8


def test_default_optimizer_is_the_thesis_sgd_and_arguments_are_checked():
    module = PointClassifier(DGCNN(3, 2, k=4, conv_channels=(4,), head_channels=()), num_classes=2, loss="ce")
    opt = module.configure_optimizers()
    assert isinstance(opt, torch.optim.SGD)
    assert opt.defaults["lr"] == 1e-4 and opt.defaults["momentum"] == 0.9
    with pytest.raises(ValueError, match="class_names"):
        PointClassifier(FixedLogits(), num_classes=3, class_names=["a"])
    with pytest.raises(ValueError, match="logits"):
        PointClassifier(FixedLogits(), num_classes=4, loss="ce")(
            Batch.from_data_list(scoring_windows(), follow_batch=FOLLOW)
        )


def test_logit_adjusted_module_reads_the_datamodule_counts_and_learns():
    torch.manual_seed(0)
    model = DGCNN(3, 2, k=6, conv_channels=(16, 16), head_channels=(16,), dropout=0.0)
    module = PointClassifier(
        model, num_classes=2, loss="logit_adjusted", logit_tau=1.0, optimizer=lambda p: torch.optim.Adam(p, lr=1e-2)
    )
    assert module.loss_fn is None  # no priors yet: taken at setup
    fit = trainer(max_steps=30, check_val_every_n_epoch=10_000, num_sanity_val_steps=0)
    fit.fit(module, WeightedData())
    assert module.hparams.class_prior == [300.0, 100.0]
    assert module.loss_fn.prior.tolist() == [300.0, 100.0] and module.loss_fn.weight is None
    assert "tau=1.0" in repr(module.loss_fn)
    val = fit.validate(module, WeightedData(), verbose=False)[0]
    assert val["val/f1_macro"] > 0.8
