"""Point-wise classification losses: class-weighted cross-entropy, focal loss and the
logit-adjusted cross-entropy.

All take logits ``[N, C]`` and integer targets ``[N]``; class weights are a ``[C]``
tensor, usually the Eq. 5.1 weights :math:`w_c = 1/\\log(1.2 + h'_c)` computed from the
training label histogram by the datamodule (``RadarDataModule.class_weights``); the
logit-adjusted loss takes the class priors of the same histogram instead.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

LOSSES = ("weighted_ce", "focal", "ce", "logit_adjusted")


def _check(logits: Tensor, target: Tensor, weight: Tensor | None) -> None:
    if logits.dim() != 2 or target.dim() != 1 or logits.size(0) != target.size(0):
        raise ValueError(f"loss: logits {tuple(logits.shape)} and target {tuple(target.shape)} must be [N, C] and [N]")
    if weight is not None and weight.numel() != logits.size(1):
        raise ValueError(
            f"loss: {weight.numel()} class weights for {logits.size(1)} classes; pass one weight per class"
        )


def weighted_cross_entropy(logits: Tensor, target: Tensor, weight: Tensor | None) -> Tensor:
    r"""Class-weighted cross-entropy, thesis Eq. 5.5, averaged over the points.

    .. math::
        \mathcal{L}_i = -\sum_{c=1}^C w_c\, y_i^c \log \hat y_i^c = -w_{y_i}\log
        \mathrm{softmax}(z_i)_{y_i}, \qquad
        \mathcal{L} = \frac{\sum_i \mathcal{L}_i}{\sum_i w_{y_i}}      \qquad (5.5)

    The batch reduction is PyTorch's weighted mean
    (``torch.nn.functional.cross_entropy(..., weight=w)``): dividing by
    :math:`\sum_i w_{y_i}` keeps the loss scale independent of the class mix of the
    batch. ``weight=None`` is plain cross-entropy.
    """
    _check(logits, target, weight)
    if weight is not None:
        weight = weight.to(device=logits.device, dtype=logits.dtype)
    return F.cross_entropy(logits, target, weight=weight)


def focal_loss(logits: Tensor, target: Tensor, gamma: float = 2.0, alpha: Tensor | None = None) -> Tensor:
    r"""Multi-class focal loss (Lin et al., "Focal Loss for Dense Object Detection").

    .. math::
        \mathrm{FL}_i = -\alpha_{y_i} (1 - p_{i,y_i})^\gamma \log p_{i,y_i}, \qquad
        \mathcal{L} = \frac{\sum_i \mathrm{FL}_i}{\sum_i \alpha_{y_i}}

    with :math:`p_i = \mathrm{softmax}(z_i)` and :math:`\alpha` the class weights
    (Eq. 5.1; ``None``: all ones, the denominator is then N). The reduction matches
    :func:`weighted_cross_entropy`, so at ``gamma=0`` the focal loss *equals* the
    class-weighted cross-entropy of Eq. 5.5.
    """
    _check(logits, target, alpha)
    if gamma < 0:
        raise ValueError(f"focal_loss: gamma={gamma} must be >= 0")
    log_p = F.log_softmax(logits, dim=-1).gather(1, target[:, None]).squeeze(1)
    modulation = (1.0 - log_p.exp()).clamp(min=0.0) ** gamma if gamma > 0 else 1.0
    per_point = -modulation * log_p
    if alpha is None:
        return per_point.mean()
    a = alpha.to(device=logits.device, dtype=logits.dtype)[target]
    return (a * per_point).sum() / a.sum()


def logit_adjusted_cross_entropy(logits: Tensor, target: Tensor, prior: Tensor, tau: float = 1.0) -> Tensor:
    r"""Logit-adjusted cross-entropy (Menon et al., "Long-tail learning via logit
    adjustment", ICLR 2021), averaged over the points.

    .. math::
        \mathcal{L}_i = -\log \mathrm{softmax}(z_i + \tau \log \pi)_{y_i}

    with :math:`\pi` the class priors (training label frequencies, :math:`\sum_c \pi_c = 1`).
    The offsets live in the loss only: the model's own logits :math:`z` are what is
    evaluated, and their argmax estimates the class of highest balanced (per-class mean)
    posterior for :math:`\tau = 1`, instead of re-weighting the points as Eq. 5.5 does. A
    class of prior 0 never is a target; its prior is clamped to the smallest positive one
    so the offset stays finite.
    """
    _check(logits, target, prior)
    if tau < 0:
        raise ValueError(f"logit_adjusted_cross_entropy: tau={tau} must be >= 0")
    prior = prior.to(device=logits.device, dtype=logits.dtype)
    if not bool(torch.isfinite(prior).all()) or bool((prior < 0).any()) or float(prior.sum()) <= 0:
        raise ValueError(f"logit_adjusted_cross_entropy: priors {prior.tolist()} must be >= 0 with a positive sum")
    prior = prior / prior.sum()
    prior = prior.clamp(min=float(prior[prior > 0].min()))
    return F.cross_entropy(logits + tau * prior.log(), target)


class PointLoss(nn.Module):
    """Loss by name: ``"weighted_ce"`` (Eq. 5.5), ``"focal"`` (Lin et al.), ``"ce"``,
    ``"logit_adjusted"`` (Menon et al.).

    ``weight`` are the class weights ([C], Eq. 5.1); ``"weighted_ce"`` requires them,
    ``"focal"`` uses them as alpha when given, ``"ce"`` and ``"logit_adjusted"`` ignore them.
    ``prior`` ([C] class frequencies or counts) is required by ``"logit_adjusted"``, with
    ``tau`` its scale.
    """

    def __init__(
        self,
        name: str = "weighted_ce",
        weight: Tensor | None = None,
        gamma: float = 2.0,
        prior: Tensor | None = None,
        tau: float = 1.0,
    ):
        super().__init__()
        if name not in LOSSES:
            raise ValueError(f"loss={name!r} must be one of {LOSSES}")
        if name == "weighted_ce" and weight is None:
            raise ValueError(
                "loss='weighted_ce' needs class weights: pass class_weights, use a datamodule "
                "with a class_weights attribute, or set loss='ce'"
            )
        if name == "logit_adjusted" and prior is None:
            raise ValueError(
                "loss='logit_adjusted' needs class priors: pass class_prior, or use a datamodule "
                "with a class_counts attribute"
            )
        self.name, self.gamma, self.tau = name, float(gamma), float(tau)
        w = None if weight is None or name in ("ce", "logit_adjusted") else torch.as_tensor(weight, dtype=torch.float32)
        self.register_buffer("weight", w, persistent=False)
        p = None if prior is None or name != "logit_adjusted" else torch.as_tensor(prior, dtype=torch.float32)
        self.register_buffer("prior", p, persistent=False)

    def forward(self, logits: Tensor, target: Tensor) -> Tensor:
        if self.name == "focal":
            return focal_loss(logits, target, gamma=self.gamma, alpha=self.weight)
        if self.name == "logit_adjusted":
            return logit_adjusted_cross_entropy(logits, target, self.prior, self.tau)
        return weighted_cross_entropy(logits, target, self.weight)

    def extra_repr(self) -> str:
        extra = f", tau={self.tau}" if self.name == "logit_adjusted" else ""
        return f"name={self.name!r}, gamma={self.gamma}, weighted={self.weight is not None}{extra}"


__all__ = ["LOSSES", "PointLoss", "focal_loss", "logit_adjusted_cross_entropy", "weighted_cross_entropy"]
