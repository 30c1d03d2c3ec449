"""The smoothers' view of a mesh: movable units, their edges and stars (built once).

A unit is a set of nodes that move together (one interior node; a periodic pair),
optionally restricted to a subspace (an orthonormal basis of allowed directions).
Everything here depends on the topology and on which nodes may move, never on a
displacement, so a :class:`Units` is built once per base mesh and mode and reused
for every design.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..mesh import Topology


@dataclass(frozen=True)
class Units:
    """CSR arrays consumed by the compiled smoothers.

    u_ptr, u_nodes : (U+1,), (C,) copies of each unit; the first copy represents it
    node_unit : (N,) unit of each node, -1 for nodes that do not move
    ue_ptr, ue_from, ue_to : (U+1,), (E,), (E,) edges from each copy to its neighbours
    us_ptr, us_verts, us_loc : (U+1,), (S, d+1), (S,) star cells (their vertices, a copy of the
        cell rows) and the copy's local index in them
    basis : (U, d, d) orthonormal allowed directions (rows), ndof : (U,) how many
    """

    u_ptr: np.ndarray
    u_nodes: np.ndarray
    node_unit: np.ndarray
    ue_ptr: np.ndarray
    ue_from: np.ndarray
    ue_to: np.ndarray
    us_ptr: np.ndarray
    us_verts: np.ndarray
    us_loc: np.ndarray
    basis: np.ndarray
    ndof: np.ndarray

    @property
    def n_units(self) -> int:
        return len(self.u_ptr) - 1

    @property
    def representatives(self) -> np.ndarray:
        return self.u_nodes[self.u_ptr[:-1]]

    def arrays(self) -> tuple:
        return (self.u_ptr, self.u_nodes, self.node_unit, self.ue_ptr, self.ue_from, self.ue_to,
                self.us_ptr, self.us_verts, self.us_loc, self.basis, self.ndof)


@njit(cache=True)
def _stable_order(keys, ptr):
    """The stable sort order of keys in [0, len(ptr) - 1) given their CSR pointer: a counting
    sort, linear in len(keys) (numpy's stable argsort of int64 is a merge sort)."""
    fill = ptr[:-1].copy()
    order = np.empty(keys.shape[0], dtype=np.int64)
    for i in range(keys.shape[0]):
        order[fill[keys[i]]] = i
        fill[keys[i]] += 1
    return order


@njit(cache=True, parallel=True)
def edge_lengths(x, ue_from, ue_to):
    """|x[to] - x[from]| of every unit edge (numpy's fancy-indexed differences and norm took
    0.036 s of the 1.2 M-tetrahedron duct's set-up)."""
    out = np.empty(ue_to.shape[0])
    for k in prange(ue_to.shape[0]):
        s = 0.0
        for m in range(x.shape[1]):
            t = x[ue_to[k], m] - x[ue_from[k], m]
            s += t * t
        out[k] = np.sqrt(s)
    return out


def _group(keys: np.ndarray, values: list[np.ndarray], n_groups: int):
    """Sort values by key (stable) and return the CSR pointer and the sorted values."""
    ptr = np.concatenate([[0], np.cumsum(np.bincount(keys, minlength=n_groups))]).astype(np.int64)
    order = _stable_order(np.ascontiguousarray(keys, dtype=np.int64), ptr)
    return ptr, [np.ascontiguousarray(v[order]) for v in values]


def _expand(ptr: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entries ptr[n]..ptr[n+1] for every n in nodes: (owner node, entry index)."""
    counts = ptr[nodes + 1] - ptr[nodes]
    owner = np.repeat(nodes, counts)
    start = np.repeat(ptr[nodes] - np.cumsum(counts) + counts, counts)
    return owner, np.arange(counts.sum()) + start


def build_units(topology: Topology, node_unit: np.ndarray, basis: np.ndarray) -> Units:
    """Build the unit arrays.

    node_unit : (N,) int, unit id of each node (0..U-1) or -1 when the node is fixed;
        several nodes with the same id are copies that move together.
    basis : (U, d, d) rows = allowed directions; rows past ndof are zero.
    """
    node_unit = np.ascontiguousarray(node_unit, dtype=np.int64)
    n_units = int(node_unit.max()) + 1 if node_unit.size and node_unit.max() >= 0 else 0
    basis = np.ascontiguousarray(basis, dtype=np.float64).reshape(n_units, topology.dim, topology.dim)
    ndof = np.count_nonzero(np.abs(basis).sum(axis=2) > 0, axis=1).astype(np.int64)
    movable = np.flatnonzero(node_unit >= 0)
    u_ptr, (u_nodes,) = _group(node_unit[movable], [movable], n_units)
    # edges from every copy to its neighbours, grouped by unit
    owner, k = _expand(topology.node_ptr, movable)
    ue_ptr, (ue_from, ue_to) = _group(node_unit[owner], [owner, topology.node_adj[k]], n_units)
    # star cells of every copy, grouped by unit
    owner, k = _expand(topology.cell_ptr, movable)
    us_ptr, (us_cell, us_loc) = _group(node_unit[owner], [topology.cell_idx[k], topology.cell_loc[k]],
                                       n_units)
    # each star's cells copied out in visiting order: a sweep reads a unit's star as one
    # contiguous block instead of one random row of the cell array per cell (3D, 1.2 M tetrahedra,
    # in the sweep's colour order: 1.9 -> 0.5 us per star gathered; 48 bytes per tetrahedron)
    us_verts = np.take(topology.cells.astype(np.int32), us_cell, axis=0)   # (fancy indexing: 8x slower)
    return Units(u_ptr, u_nodes, node_unit, ue_ptr, ue_from.astype(np.int64), ue_to.astype(np.int64),
                 us_ptr, us_verts, us_loc.astype(np.int64), basis, ndof)
