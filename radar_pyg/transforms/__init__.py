"""PyG BaseTransforms for radar windows, one concern per module (docs/architecture.md).

Order of a typical pipeline::

    FixedPoints -> RadiusGraph -> NodeDegree -> GraphFourierFeatures -> AssembleFeatures
    -> RadarAugmentation (training only)

(:class:`~radar_pyg.data.RadarDataModule` caches ``RadiusGraph -> NodeDegree ->
GraphFourierFeatures -> DropEdges`` on the full window and runs the rest per access.)
"""

from __future__ import annotations

from radar_pyg.transforms.augment import GaussianFeatureNoise, RadarAugmentation, RandomFeatureScale
from radar_pyg.transforms.cluster import ClusterDetections
from radar_pyg.transforms.degree import NodeDegree
from radar_pyg.transforms.drop_edges import DropEdges
from radar_pyg.transforms.features import FEATURE_PRESETS, AssembleFeatures, feature_statistics
from radar_pyg.transforms.fixed_points import FixedPoints
from radar_pyg.transforms.gft import GraphFourierFeatures
from radar_pyg.transforms.radius_graph import RadiusGraph
from radar_pyg.transforms.spread import NeighbourhoodSpread

__all__ = [
    "FixedPoints",
    "RadiusGraph",
    "NodeDegree",
    "NeighbourhoodSpread",
    "GraphFourierFeatures",
    "DropEdges",
    "AssembleFeatures",
    "FEATURE_PRESETS",
    "feature_statistics",
    "GaussianFeatureNoise",
    "RandomFeatureScale",
    "RadarAugmentation",
    "ClusterDetections",
]
