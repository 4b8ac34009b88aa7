"""Moving a PyG batch to the training device: its tensors only.

Lightning's default ``transfer_batch_to_device`` calls ``Batch.to(device)``, and PyG's
``Data.apply`` walks every attribute with ``recursive_apply``, which visits each element of a
list attribute in turn. A radar batch carries one ``uuid`` string per original detection
(``window_to_data``: thousands a window), so moving a training batch to the CPU it is
already on took a sizeable share of a RADAR-DGCNN step (measured in docs/benchmarks.md,
"Moving a batch to the device"). :func:`move_batch` hands ``Data.to`` the names of the
tensor attributes, so lists, strings and numbers are left as they are (they are not device
data) and every tensor moves exactly as with the default. ``RadarDataModule`` uses it as its
``transfer_batch_to_device`` hook (Lightning takes a data module's hook over the model's).
"""

from __future__ import annotations

from typing import Any

import torch
from lightning.fabric.utilities.apply_func import move_data_to_device
from torch import Tensor
from torch_geometric.data import Data

# As Lightning's move_data_to_device: a copy to these device types is blocking.
_BLOCKING_DEVICE_TYPES = ("cpu", "mps")


def move_batch(batch: Any, device: torch.device | str) -> Any:
    """``batch`` with every tensor on ``device``.

    A homogeneous PyG ``Data`` / ``Batch``: ``batch.to(device, *tensor_keys)`` (the same
    object, as ``Data.to``; non-tensor attributes untouched, ``non_blocking`` where Lightning
    uses it). A list of them (the draws of :mod:`radar_pyg.data.draws`): a list of each moved
    so. Anything else (a dict, a tuple, a ``HeteroData``): Lightning's ``move_data_to_device``.
    """
    device = torch.device(device)
    if isinstance(batch, list) and batch and all(isinstance(b, Data) for b in batch):
        return [move_batch(b, device) for b in batch]
    if not isinstance(batch, Data):
        return move_data_to_device(batch, device)
    keys = [key for key in batch.keys() if isinstance(batch[key], Tensor)]
    if not keys:
        return batch
    return batch.to(device, *keys, non_blocking=device.type not in _BLOCKING_DEVICE_TYPES)
