"""The fixed point count of thesis Section 5.1 (3072 for RadarScenes, 625 for nuScenes)."""

from __future__ import annotations

from typing import Optional

import torch
from torch import Tensor
from torch_geometric.data import Data
from torch_geometric.transforms import BaseTransform

from radar_pyg._validate import check_choice, check_int, check_real, check_seed
from radar_pyg.transforms._names import check_name
from radar_pyg.transforms.augment import RandomStream, mix_seed

__all__ = ["FixedPoints"]

_MODES = ("label", "proxy", "random")
_FILLS = ("random", "one")


class FixedPoints(BaseTransform):
    r"""Brings a window to exactly ``num_points`` points, keeping every detection scorable.

    Thesis Section 5.1: "If the 500 ms long time window yields more than 3072 reflections,
    reflections belonging to the static class are eliminated. Conversely, if the number of
    measured reflections is less than 3072, one reflection is repeatedly sampled."

    **Not** :class:`torch_geometric.transforms.FixedPoints`, which draws ``num`` indices
    uniformly *with replacement* by default (so even a window with more than N points gets
    repeats and loses points at random), keeps edge attributes that no longer match the
    nodes, draws from the global numpy / torch RNGs and keeps no record of what it dropped.
    This one keeps every point when M <= N, chooses what to drop by ``mode``, records the
    dropped detections so that each is still scored, removes the edges and can be seeded per
    window.

    With M the window's points and N = ``num_points``:

    - **M > N**: drop k = M - N points. Each point gets a drop group; the k points dropped
      are the first k of a random permutation stably sorted by group (random order inside
      a group, group 0 first):

      - ``mode="proxy"`` (the default; label-free, so right for validation, test and any
        pipeline that must not look at ``y``): group 0 =
        ``|proxy_field| < proxy_threshold``, the points that look static, i.e. near-zero
        ego-motion-compensated radial velocity (default 0.2 m/s, within the 0.1-0.3 m/s
        spread of static points' ``vr_compensated``). Then the rest at random (not by
        ascending speed, which would drop slow pedestrians first). Objects moving
        tangentially to the sensor also have a small radial velocity and may be dropped:
        that is why dropped points are still scored. ``y`` is never read for the choice.
      - ``mode="label"`` (the thesis protocol; reads ``y``, so for training and for
        reproducing the thesis only, and only when asked for: selecting by ``y`` at
        evaluation shows the model which points are not static): group 0 =
        ``y == static_class``. A non-static point is never dropped while a static one remains.
      - ``mode="random"``: one group, uniform drop.

      The kept points stay in their input order.
    - **M < N**: the M points, then N - M points drawn from them uniformly *with
      replacement* (``fill="random"``, each extra point an independent draw, so no single
      reflection is weighted N - M times). ``fill="one"`` repeats one randomly chosen
      reflection N - M times, the literal reading of the thesis sentence.
    - **M == N**: the points unchanged.

    Attributes (contract of ``docs/architecture.md``, section "Data"):

    - every tensor whose ``size(0)`` equals the node count (except ``dropped_*``) is
      indexed by the selection, so ``det_index`` is carried and repeats share it;
    - ``det_index`` (``arange(M)``), ``score_mask`` (all True), ``num_detections`` (M) and
      empty ``dropped_*`` are created when absent (plain PyG ``Data``);
    - ``score_mask`` is True on exactly one occurrence (the first) of each kept detection
      that was scored on input, False on repeats;
    - scored detections no longer present are *appended* to ``dropped_pos``,
      ``dropped_y`` (only if ``y`` exists), ``dropped_<proxy_field>`` (only if that node
      attribute exists: the STATIC threshold by speed band reads it) and
      ``dropped_det_index``; evaluation gives them the prediction of their nearest kept
      point, so every original detection is scored exactly once: kept with ``score_mask``
      or dropped;
    - every attribute whose name contains ``"edge"`` (``edge_index``, ``edge_weight``,
      ``edge_attr``) is removed: it no longer matches the nodes; a later ``RadiusGraph``
      rebuilds the edges. Node features computed before it (``deg``, ``gft_*``) are
      carried as they are: :class:`~radar_pyg.data.RadarDataModule` computes them on the
      full window on purpose, so they stay exact whatever FixedPoints drops or repeats
      (repeats at distance 0 would otherwise inflate the degree).

    Randomness (pass at most one of ``seed`` / ``generator``):

    - ``seed``: deterministic *per window* (validation / test): the draw depends only on
      ``seed``, ``data.sequence`` and ``data.window`` (when present), not on call order,
      epoch or DataLoader worker;
    - ``generator``: a stream, different on each call (training), see
      :class:`~radar_pyg.transforms.augment.RandomStream`;
    - neither: torch's global RNG (training under ``lightning.seed_everything``).

    Args:
        num_points: N (3072 RadarScenes, 625 nuScenes).
        mode: ``"proxy"`` (default), ``"label"`` or ``"random"`` (how to drop above N).
        static_class: class index of static in ``y`` (5 = ``BenchmarkClass.STATIC``).
        proxy_field: node attribute read by ``"proxy"`` (``"vr_compensated"``).
        proxy_threshold: m/s below which ``|proxy_field|`` looks static.
        fill: ``"random"`` or ``"one"`` (how to fill below N).
        seed / generator: see "Randomness" above.
    """

    def __init__(
        self,
        num_points: int = 3072,
        mode: str = "proxy",
        static_class: int = 5,
        proxy_field: str = "vr_compensated",
        proxy_threshold: float = 0.2,
        fill: str = "random",
        seed: Optional[int] = None,
        generator: Optional[torch.Generator] = None,
    ):
        owner = "FixedPoints"
        self.num_points = check_int(num_points, "num_points", minimum=1, owner=owner)
        self.mode = check_choice(mode, "mode", _MODES, owner=owner)
        self.static_class = check_int(static_class, "static_class", minimum=0, owner=owner)
        self.proxy_field = check_name(proxy_field, "proxy_field", owner)
        self.proxy_threshold = check_real(proxy_threshold, "proxy_threshold", 0, unit="m/s", owner=owner)
        self.fill = check_choice(fill, "fill", _FILLS, owner=owner)
        self.seed = check_seed(seed, owner=owner)
        if seed is not None and generator is not None:
            raise ValueError("FixedPoints: pass either seed or generator, not both")
        self._stream = RandomStream(None, generator, owner)

    # -- randomness ---------------------------------------------------------------------
    def _generator(self, data: Data) -> Optional[torch.Generator]:
        if self.seed is None:
            return self._stream.get()
        ident = (getattr(data, "sequence", None), getattr(data, "window", None))
        ident = tuple(v.tolist() if isinstance(v, Tensor) else v for v in ident)
        return torch.Generator().manual_seed(mix_seed("FixedPoints", self.seed, *ident))

    # -- selection ----------------------------------------------------------------------
    def _drop_group(self, data: Data, num_nodes: int) -> Optional[Tensor]:
        """0 = drop first, 1 = after; None = one group. Checks the attribute it reads."""
        if self.mode == "random":
            return None
        if self.mode == "label":
            y = self._node_attr(data, "y", num_nodes)
            return (y.view(num_nodes, -1)[:, 0] != self.static_class).long().cpu()
        v = self._node_attr(data, self.proxy_field, num_nodes)
        if not v.is_floating_point():
            raise ValueError(f"FixedPoints: proxy_field '{self.proxy_field}' must be a float tensor, got {v.dtype}")
        return (v.view(num_nodes, -1)[:, 0].abs() >= self.proxy_threshold).long().cpu()

    def _node_attr(self, data: Data, key: str, num_nodes: int) -> Tensor:
        value = getattr(data, key, None)
        if not isinstance(value, Tensor) or value.dim() == 0 or value.size(0) != num_nodes:
            raise ValueError(
                f"FixedPoints(mode={self.mode!r}): the Data needs a node attribute '{key}' "
                f"[{num_nodes}] (produced by radar_pyg.io.window.window_to_data); "
                + (
                    "use mode='proxy' or 'random' for unlabelled data"
                    if key == "y"
                    else "set proxy_field or use mode='random'"
                )
            )
        return value

    def select(self, data: Data) -> Tensor:
        """The selected node indices [num_points] (input order, then repeats)."""
        num_nodes = data.num_nodes
        if not num_nodes:
            raise ValueError("FixedPoints: the window has no points; filter empty windows out before FixedPoints")
        group = self._drop_group(data, num_nodes)
        generator = self._generator(data)
        n = self.num_points
        if num_nodes > n:
            order = torch.randperm(num_nodes, generator=generator)
            if group is not None:
                order = order[torch.sort(group[order], stable=True).indices]
            return torch.sort(order[num_nodes - n :]).values
        if num_nodes < n:
            if self.fill == "one":
                extra = torch.randint(num_nodes, (1,), generator=generator).expand(n - num_nodes)
            else:
                extra = torch.randint(num_nodes, (n - num_nodes,), generator=generator)
            return torch.cat([torch.arange(num_nodes), extra])
        return torch.arange(num_nodes)

    # -- transform ----------------------------------------------------------------------
    def forward(self, data: Data) -> Data:
        num_nodes = data.num_nodes
        if getattr(data, "pos", None) is None:
            raise ValueError("FixedPoints: the Data has no 'pos' (produced by radar_pyg.io.window.window_to_data)")
        sel = self.select(data)
        device = data.pos.device
        det_index = getattr(data, "det_index", None)
        if det_index is None:
            det_index = torch.arange(num_nodes, device=device)
            data.det_index = det_index
        score_mask = getattr(data, "score_mask", None)
        if score_mask is None:
            score_mask = torch.ones(num_nodes, dtype=torch.bool, device=device)
            data.score_mask = score_mask
        score_mask = score_mask.to(torch.bool)
        for key in ("det_index", "score_mask"):
            if data[key].dim() != 1 or data[key].size(0) != num_nodes:
                raise ValueError(f"FixedPoints: '{key}' must have shape [{num_nodes}], got {tuple(data[key].shape)}")
        if getattr(data, "num_detections", None) is None:
            data.num_detections = int(det_index.max()) + 1 if num_nodes else 0

        sel = sel.to(device)
        new_det = det_index[sel]
        # Scored detections on input (first scored node of each), as a lookup by det_index.
        size = int(det_index.max()) + 1
        scored = torch.zeros(size, dtype=torch.bool, device=device)
        scored[det_index[score_mask]] = True
        # score_mask: first occurrence in the selection of each detection scored on input.
        new_mask = first_occurrence(new_det, scored[new_det])
        # Dropped: scored on input and absent from the selection; one node each.
        present = torch.zeros(size, dtype=torch.bool, device=device)
        present[new_det] = True
        lost_node = score_mask & ~present[det_index]
        lost_node &= first_occurrence(det_index, lost_node)
        self._append_dropped(data, lost_node)

        for key in list(data.keys()):
            value = data[key]
            if "edge" in key:
                del data[key]
            elif key.startswith("dropped_") or key in ("det_index", "score_mask"):
                continue
            elif isinstance(value, Tensor) and value.dim() > 0 and value.size(0) == num_nodes:
                data[key] = value[sel]
        data.det_index, data.score_mask = new_det, new_mask
        if "num_nodes" in data.keys():
            data.num_nodes = sel.numel()
        return data

    def _append_dropped(self, data: Data, lost_node: Tensor) -> None:
        pos, y, det_index = data.pos, getattr(data, "y", None), data.det_index
        new = {"dropped_pos": pos[lost_node], "dropped_det_index": det_index[lost_node]}
        if isinstance(y, Tensor) and y.dim() > 0 and y.size(0) == lost_node.numel():
            new["dropped_y"] = y[lost_node]
        proxy = getattr(data, self.proxy_field, None)
        if isinstance(proxy, Tensor) and proxy.dim() > 0 and proxy.size(0) == lost_node.numel():
            new["dropped_" + self.proxy_field] = proxy[lost_node]
        for key, value in new.items():
            old = getattr(data, key, None)
            if old is None:
                old = value.new_empty((0, *value.shape[1:]))
            elif old.shape[1:] != value.shape[1:]:
                raise ValueError(
                    f"FixedPoints: existing '{key}' has shape {tuple(old.shape)}, "
                    f"incompatible with {tuple(value.shape)}"
                )
            data[key] = torch.cat([old, value.to(old.dtype)], dim=0)

    def __repr__(self) -> str:
        generator = self._stream.generator
        generator = "None" if generator is None else f"torch.Generator(initial_seed={generator.initial_seed()})"
        return (
            f"{self.__class__.__name__}(num_points={self.num_points!r}, mode={self.mode!r}, "
            f"static_class={self.static_class!r}, proxy_field={self.proxy_field!r}, "
            f"proxy_threshold={self.proxy_threshold!r}, fill={self.fill!r}, seed={self.seed!r}, "
            f"generator={generator})"
        )


def first_occurrence(index: Tensor, mask: Tensor) -> Tensor:
    """True on the first position ``i`` with ``mask[i]`` of each value of ``index``."""
    out = torch.zeros_like(mask)
    if not bool(mask.any()):
        return out
    pos = torch.nonzero(mask).view(-1)
    size = int(index.max()) + 1
    first = torch.full((size,), index.numel(), dtype=torch.long, device=index.device)
    first.scatter_reduce_(0, index[pos], pos, reduce="amin")
    out[first[first < index.numel()]] = True
    return out
