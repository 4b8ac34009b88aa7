"""The padded neighbour table behind the fused EdgeConv of :mod:`radar_pyg.nn.blocks` and the
Point-GNN layer of :mod:`radar_pyg.nn.pointgnn`: per point its neighbour list, visited in
blocks of bounded memory, with the per-channel neighbour max and the sparse adjacency the
exact backward passes need."""

from __future__ import annotations

import warnings
from typing import Optional

import numpy as np
import torch
from torch import Tensor

_EDGE_BLOCK_BYTES = 8 * 2**20  # one [width, rows, C] block of gathered neighbour values (8 MiB:
# measured ~20 ms/window faster than 64 MiB at 3072 points, the max then reads from cache)


class _Neighbourhood:
    """Neighbour lists of the N points as a padded table, with the counts the maths needs.

    ``table [N, W]``: row i lists N(i) (global indices; duplicate edges repeat), padded with
    ``pad[i]``, a member of N(i) (repeating a member changes no max); ``deg [N]`` = |N(i)|;
    ``cnt [N]`` = c_j, the number of rows listing j; ``edges`` = the real (j, i) pairs.
    Padded tables are visited in degree order, in blocks cut to their own width.
    """

    def __init__(self, table: Tensor, deg: Tensor, pad: Optional[Tensor] = None, edges=None):
        self.n, self.width, self.full = *table.shape, pad is None  # full: W real entries each
        self.deg, self._edges, self._csr = deg, edges, {}
        self.num_edges = self.n * self.width if self.full else int(deg.sum())
        self.table, self.order = table, None
        self.cnt = torch.bincount(self.edges()[0], minlength=self.n)
        if not self.full:  # rows sorted by degree, so that blocks carry little padding
            order = np.argsort(deg.cpu().numpy(), kind="stable")
            self.order = torch.from_numpy(order).to(table.device)
            self.table, self.deg_sorted = table[self.order], deg[self.order]
            self.pad_sorted = pad[self.order]

    @classmethod
    def from_knn(cls, idx: Tensor, valid: Optional[Tensor]) -> "_Neighbourhood":
        if valid is None:
            return cls(idx, torch.full((idx.size(0),), idx.size(1), device=idx.device))
        front = torch.sort((~valid).to(torch.uint8), dim=1, stable=True)[1]  # real ones first
        idx, valid = idx.gather(1, front), valid.gather(1, front)
        pad = idx[:, :1]  # a real entry: every point has one (itself or a twin)
        tgt = torch.arange(idx.size(0), device=idx.device).unsqueeze(1).expand_as(idx)
        return cls(torch.where(valid, idx, pad), valid.sum(1), pad.squeeze(1), (idx[valid], tgt[valid]))

    @classmethod
    def from_edges(cls, edge_index: Tensor, n: int) -> "_Neighbourhood":
        """PyG ``edge_index`` (row 0 source j, row 1 target i) plus one self loop per point."""
        src, tgt = edge_index
        keep = src != tgt
        src, tgt = src[keep], tgt[keep]
        if tgt.numel() > 1 and bool((tgt[1:] < tgt[:-1]).any()):
            order = torch.from_numpy(np.argsort(tgt.cpu().numpy(), kind="stable")).to(tgt.device)
            src, tgt = src[order], tgt[order]
        deg = torch.bincount(tgt, minlength=n)
        slot = torch.arange(tgt.numel(), device=tgt.device) - (torch.cumsum(deg, 0) - deg)[tgt]
        loops = torch.arange(n, device=src.device)
        table = loops.unsqueeze(1).repeat(1, int(deg.max()) + 1 if n else 1)
        table[tgt, slot + 1] = src  # slot 0 is the self loop
        return cls(table, deg + 1, loops, (torch.cat([src, loops]), torch.cat([tgt, loops])))

    def edges(self):
        """Real edges ``(src j, tgt i)``."""
        if self._edges is None:
            tgt = torch.arange(self.n, device=self.table.device).repeat_interleave(self.width)
            self._edges = self.table.reshape(-1), tgt
        return self._edges

    def blocks(self, channels: int, itemsize: int):
        """``(start, stop, width)`` row blocks of about ``_EDGE_BLOCK_BYTES`` of gathered values."""
        per_row = max(1, _EDGE_BLOCK_BYTES // (channels * itemsize))
        if self.full:
            step = max(1, per_row // self.width)
            for s in range(0, self.n, step):
                yield s, min(s + step, self.n), self.width
            return
        deg = self.deg_sorted.tolist()
        s = 0
        while s < self.n:
            e = min(self.n, s + max(1, per_row // deg[s]))
            e = min(e, s + max(1, per_row // deg[e - 1]))
            yield s, e, deg[e - 1]
            s = e

    def matrix(self, transpose: bool, dtype: torch.dtype) -> Tensor:
        """Sparse CSR adjacency ``A[i, j]`` = multiplicity of edge (j, i), or its transpose."""
        if (transpose, dtype) not in self._csr:
            if self.full and not transpose:  # kNN: rows of k, as they are
                crow = torch.arange(0, self.num_edges + 1, self.width)
                col, val = self.table.reshape(-1).cpu(), torch.ones(self.num_edges)
            else:
                import scipy.sparse as sp

                src, tgt = (t.cpu().numpy() for t in self.edges())
                a = sp.csr_matrix((np.ones(src.size, np.float32), (tgt, src)), shape=(self.n,) * 2)
                a = (a.T if transpose else a).tocsr()
                crow, col, val = (
                    torch.from_numpy(v) for v in (a.indptr.astype(np.int64), a.indices.astype(np.int64), a.data)
                )
            with warnings.catch_warnings():  # "sparse CSR support is in beta state"
                warnings.simplefilter("ignore", UserWarning)
                self._csr[transpose, dtype] = torch.sparse_csr_tensor(
                    crow, col, val.to(dtype), (self.n, self.n), check_invariants=False
                ).to(self.table.device)
        return self._csr[transpose, dtype]

    def neighbour_max(self, values: Tensor, shift: Optional[Tensor], need_index: bool):
        r"""Per point and channel :math:`m_i = \max_{j\in N(i)} v_j`, its argmax ``j*``
        (``need_index``) and :math:`\sum_{(i,j)} (v_j + s_i)^2` (``shift`` s given)."""
        n, c = values.shape
        mx = values.new_empty(n, c)
        arg = torch.empty(n, c, dtype=torch.long, device=values.device) if need_index else None
        sq = values.new_zeros(c) if shift is not None else None
        if shift is not None and not self.full:
            shift = shift[self.order]
        for s, e, w in self.blocks(c, values.element_size()):
            nb = self.table[s:e, :w]
            g = values.index_select(0, nb.t().reshape(-1)).view(w, e - s, c)  # [slot, row, C]
            m = torch.amax(g, 0, out=mx[s:e])
            if need_index:  # argmax slot: the largest slot holding the max (fast vectorised)
                small = w <= 256
                slot = torch.arange(w, device=g.device, dtype=torch.uint8 if small else torch.int32)
                hit = (g == m).view(torch.uint8)  # bool -> 0/1 bytes, no copy
                hit = (hit if small else hit.to(torch.int32)).mul_(slot.view(w, 1, 1))
                arg[s:e] = nb.gather(1, hit.amax(0).long())
            if shift is not None:
                sq += g.add_(shift[s:e]).square_().sum((0, 1))
                if not self.full:  # remove the padding entries, copies of v_pad + s_i
                    extra = (w - self.deg_sorted[s:e]).to(values.dtype).unsqueeze(1)
                    pad = values.index_select(0, self.pad_sorted[s:e])
                    sq -= (extra * (pad + shift[s:e]).square()).sum(0)
        if not self.full:  # back from degree order to point order
            mx, arg = (t if t is None else torch.empty_like(t).index_copy_(0, self.order, t) for t in (mx, arg))
        return mx, arg, sq
