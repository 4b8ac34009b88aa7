"""Complete transform reprs, part of the processed-cache key (issue 8, item 2); DropEdges and
the label-free FixedPoints default (item 12)."""

from __future__ import annotations

import inspect

import pytest
import torch
from torch_geometric.data import Data
from torch_geometric.transforms import BaseTransform

import radar_pyg.transforms as transforms_package
from radar_pyg.transforms import DropEdges, FixedPoints

TRANSFORMS = sorted(
    (
        getattr(transforms_package, name)
        for name in transforms_package.__all__
        if inspect.isclass(getattr(transforms_package, name))
        and issubclass(getattr(transforms_package, name), BaseTransform)
    ),
    key=lambda c: c.__name__,
)

# constructor arguments that need other valid values than the generic rule gives ("Class.arg" first)
OTHER = {
    "mode": "label",
    "fill": "one",
    "method": "spectrum",
    "response": "highpass",
    "prefix": "gf_",
    "proxy_field": "vr",
    "key": "pos",
    "attr": "degree",
    "velocity": "vr",
    "features": "raw",
    "fields": ("rcs",),
    "scales": (0.9, 1.1),
    "keys": ("x", "pos"),
    "columns": [0],
    "K": 8,
    "seed": 3,
    "ClusterDetections.backend": "sklearn",
    "generator": lambda: torch.Generator().manual_seed(3),
    "AssembleFeatures.mean": [0.5] * 8,
    "AssembleFeatures.std": [2.0] * 8,
}
BASE = {"AssembleFeatures": {"mean": [0.0] * 8, "std": [1.0] * 8}}  # mean and std go together


def other_value(cls, name: str, default):
    for key in (f"{cls.__name__}.{name}", name):
        if key in OTHER:
            return OTHER[key]() if callable(OTHER[key]) else OTHER[key]
    if isinstance(default, bool):
        return not default
    if isinstance(default, int):
        return default + 1
    if isinstance(default, float):
        return default * 1.5 + 0.25
    raise AssertionError(f"no other value for the new argument {name!r} (default {default!r}): add one to OTHER")


def arguments(cls) -> list[tuple[str, object]]:
    params = inspect.signature(cls.__init__).parameters.values()
    return [(p.name, p.default) for p in params if p.name != "self" and p.kind is p.POSITIONAL_OR_KEYWORD]


def test_every_transform_of_the_package_is_covered():
    names = {cls.__name__ for cls in TRANSFORMS}
    assert {
        "FixedPoints",
        "RadiusGraph",
        "NodeDegree",
        "NeighbourhoodSpread",
        "GraphFourierFeatures",
        "DropEdges",
        "AssembleFeatures",
        "GaussianFeatureNoise",
        "RandomFeatureScale",
        "RadarAugmentation",
    } <= names


@pytest.mark.parametrize("cls", TRANSFORMS, ids=lambda c: c.__name__)
def test_repr_states_every_constructor_argument(cls):
    base_kwargs = BASE.get(cls.__name__, {})
    base = repr(cls(**base_kwargs))
    assert base.startswith(f"{cls.__name__}(") and " at 0x" not in base
    for name, default in arguments(cls):
        default = base_kwargs.get(name, default)
        changed = repr(cls(**{**base_kwargs, name: other_value(cls, name, default)}))
        assert changed != base, f"{cls.__name__}: {name} is missing from the repr"
        if isinstance(default, float) and not isinstance(default, bool):  # full precision, not :g
            nudged = repr(cls(**{**base_kwargs, name: default * (1 + 1e-9) + 1e-12}))
            assert nudged != base, f"{cls.__name__}: {name} is rounded in the repr"


def test_gft_prefix_and_max_order_reach_the_cache_key():
    from radar_pyg.data.cache import stable_repr
    from radar_pyg.transforms import GraphFourierFeatures

    keys = {stable_repr(GraphFourierFeatures(**kw)) for kw in ({}, {"prefix": "g_"}, {"max_order": 64})}
    assert len(keys) == 3


# ------------------------------------------------------------------------------------ item 12
def test_drop_edges_removes_every_edge_attribute_only():
    data = Data(
        pos=torch.rand(4, 3),
        edge_index=torch.tensor([[0, 1], [1, 0]]),
        edge_weight=torch.ones(2),
        edge_attr=torch.ones(2, 3),
        deg=torch.ones(4),
    )
    out = DropEdges()(data)
    assert sorted(out.keys()) == ["deg", "pos"]
    assert repr(DropEdges()) == "DropEdges()" and DropEdges.__doc__
    from radar_pyg.data import datamodule

    assert not hasattr(datamodule, "DropEdges")  # one home: radar_pyg.transforms


def test_fixed_points_default_is_label_free():
    # a PyG user's pipeline: no y, or a y that must not steer the selection
    g = torch.Generator().manual_seed(0)
    data = Data(pos=torch.rand(50, 3, generator=g), vr_compensated=torch.randn(50, generator=g))
    assert FixedPoints().mode == "proxy"
    plain = FixedPoints(20, seed=1)(data.clone())  # the default must not need labels
    labelled = data.clone()
    labelled.y = torch.randint(0, 6, (50,), generator=g)
    assert torch.equal(FixedPoints(20, seed=1)(labelled).det_index, plain.det_index)
    with pytest.raises(ValueError, match="'y'"):
        FixedPoints(20, mode="label", seed=1)(data.clone())  # label mode only when asked for


def test_transforms_package_has_no_lazy_imports():
    assert not hasattr(transforms_package, "__getattr__")
    for name in transforms_package.__all__:
        assert name in vars(transforms_package), name
