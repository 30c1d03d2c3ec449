"""Greedy distance-1 colouring of the unit graph, for the parallel Gauss-Seidel sweep.

Two units are adjacent when an edge joins any copy of one to any copy of the other.
In a simplicial mesh two nodes share a cell iff they share an edge, so a unit's
visit reads no position that a same-colour unit writes: visiting one colour's units
simultaneously gives exactly the result of visiting them one after the other, in
any order, whatever the thread count.

The colouring depends only on the topology and the units, so it is built once per
base mesh and set of units.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def greedy_colours(ue_ptr, ue_to, node_unit, order):
    """Colour of every unit: the smallest one not taken by an already coloured neighbour.

    Units are coloured in the given order (deterministic)."""
    n_units = ue_ptr.shape[0] - 1
    colour = np.full(n_units, -1, dtype=np.int64)
    # stamp[c] == u + 1 <=> colour c is taken by a neighbour of u (no clearing per unit)
    stamp = np.zeros(64, dtype=np.int64)
    for i in range(n_units):
        u = order[i]
        for k in range(ue_ptr[u], ue_ptr[u + 1]):
            w = node_unit[ue_to[k]]
            if w >= 0 and w != u and colour[w] >= 0:
                c = colour[w]
                if c >= stamp.shape[0]:
                    grown = np.zeros(2 * c + 2, dtype=np.int64)
                    grown[:stamp.shape[0]] = stamp
                    stamp = grown
                stamp[c] = u + 1
        c = 0
        while c < stamp.shape[0] and stamp[c] == u + 1:
            c += 1
        colour[u] = c
    return colour


def colour_units(ue_ptr: np.ndarray, ue_to: np.ndarray, node_unit: np.ndarray,
                 largest_first: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """CSR of units by colour: (col_ptr, col_units), units ascending inside a colour.

    largest_first colours high-degree units first (stable, so still deterministic).
    On the benchmark meshes both orders give the same number of colours (2D 160k
    units: 6, 3D 53k units: 11), so index order is the default."""
    n_units = len(ue_ptr) - 1
    if largest_first:
        order = np.argsort(-np.diff(ue_ptr), kind="stable").astype(np.int64)
    else:
        order = np.arange(n_units, dtype=np.int64)
    colour = greedy_colours(ue_ptr, ue_to, node_unit, order)
    n_colours = int(colour.max()) + 1 if n_units else 0
    col_ptr = np.concatenate([[0], np.cumsum(np.bincount(colour, minlength=n_colours))]).astype(np.int64)
    col_units = np.argsort(colour, kind="stable").astype(np.int64)
    return col_ptr, col_units


@njit(cache=True)
def _greedy_colours_of_copies(c_ptr, c_nodes, node_ptr, node_adj, node_unit):
    """greedy_colours in unit order, a unit's neighbours read from its copies' rows of the node
    graph instead of from built unit edges (the same neighbours, so the same colours)."""
    n_units = c_ptr.shape[0] - 1
    colour = np.full(n_units, -1, dtype=np.int64)
    stamp = np.zeros(64, dtype=np.int64)
    for u in range(n_units):
        for c in range(c_ptr[u], c_ptr[u + 1]):
            node = c_nodes[c]
            for k in range(node_ptr[node], node_ptr[node + 1]):
                w = node_unit[node_adj[k]]
                if w >= 0 and w != u and colour[w] >= 0:
                    cw = colour[w]
                    if cw >= stamp.shape[0]:
                        grown = np.zeros(2 * cw + 2, dtype=np.int64)
                        grown[:stamp.shape[0]] = stamp
                        stamp = grown
                    stamp[cw] = u + 1
        cu = 0
        while cu < stamp.shape[0] and stamp[cu] == u + 1:
            cu += 1
        colour[u] = cu
    return colour


def colour_mesh_units(topology, node_unit: np.ndarray, c_ptr: np.ndarray, c_nodes: np.ndarray):
    """colour_units for the units given by node_unit (copies c_ptr, c_nodes: units._copies), from the
    mesh's node graph: the set-up colours its units before building their edge arrays."""
    colour = _greedy_colours_of_copies(c_ptr, c_nodes, topology.node_ptr, topology.node_adj, node_unit)
    n_colours = int(colour.max()) + 1 if len(colour) else 0
    col_ptr = np.concatenate([[0], np.cumsum(np.bincount(colour, minlength=n_colours))]).astype(np.int64)
    col_units = np.argsort(colour, kind="stable").astype(np.int64)
    return col_ptr, col_units
