"""The transforms of :class:`~radar_pyg.data.datamodule.RadarDataModule`, one way from a cached
window to a batch row.

* :func:`cached_transform` (the dataset's ``pre_transform``, run once per window and cached):
  ``RadiusGraph`` (Eq. 5.2, 5.3) then only the graph features the feature list names
  (``NodeDegree``, ``NeighbourhoodSpread``, ``GraphFourierFeatures``), then ``DropEdges``
  (the graph of the full window is not stored); ``None`` when the list needs no graph.
* :func:`access_transform` (applied at every access): ``FixedPoints`` (the window's points,
  label-free at evaluation) ``-> RadiusGraph`` (on the kept points) ``-> AssembleFeatures``
  (``data.x``, standardised by the given mean / std) ``-> RadarAugmentation`` (training, when
  asked).
"""

from __future__ import annotations

from typing import Optional, Sequence

from torch_geometric.transforms import Compose


def cached_transform(features: Sequence[str], radius: float, sigma: float, gft_method: str) -> Optional[Compose]:
    """The per-window transform cached by the dataset for the feature names ``features``."""
    from radar_pyg.transforms import DropEdges, GraphFourierFeatures, NeighbourhoodSpread, NodeDegree, RadiusGraph

    names = set(features)
    gft_fields = tuple(n[4:] for n in features if n.startswith("gft_"))
    steps = []
    if names & {"deg", "spread"} or gft_fields:
        steps.append(RadiusGraph(r=radius, sigma=sigma))
    if "deg" in names:
        steps.append(NodeDegree())
    if "spread" in names:
        steps.append(NeighbourhoodSpread())
    if gft_fields:
        steps.append(GraphFourierFeatures(fields=gft_fields, method=gft_method))
    return Compose([*steps, DropEdges()]) if steps else None


def access_transform(
    num_points: int,
    selection: str,
    static_class: int,
    radius: float,
    sigma: float,
    features,
    velocity: str,
    mean: Optional[Sequence[float]],
    std: Optional[Sequence[float]],
    seed: Optional[int] = None,
    augment: bool = False,
) -> Compose:
    """The transform of every access: ``seed`` given, the FixedPoints draw is deterministic per
    window (evaluation); ``None``, it follows the global random stream (training)."""
    from radar_pyg.transforms import AssembleFeatures, FixedPoints, RadarAugmentation, RadiusGraph

    steps = [
        FixedPoints(num_points, mode=selection, static_class=static_class, seed=seed),
        RadiusGraph(r=radius, sigma=sigma),
        AssembleFeatures(features, velocity=velocity, mean=mean, std=std),
    ]
    if augment:
        steps.append(RadarAugmentation())
    return Compose(steps)


__all__ = ["cached_transform", "access_transform"]
