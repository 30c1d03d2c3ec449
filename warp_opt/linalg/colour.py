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
def greedy_colours(ptr, adj, node_unit, order, c_ptr, c_nodes):
    """Colour of every unit: the smallest one not taken by an already coloured neighbour.

    Unit u's copies are c_nodes[c_ptr[u]:c_ptr[u + 1]], a copy c's neighbours the nodes
    adj[ptr[c]:ptr[c + 1]], and node_unit maps a node to its unit (-1: none).  The units are
    coloured in the given order (deterministic); a unit's colour depends on the set of its
    neighbours' colours only, not on the order they are read in.  (A matrix's rows: the copies
    and the node map the identity.)"""
    n_units = c_ptr.shape[0] - 1
    colour = np.full(n_units, -1, dtype=np.int64)
    # stamp[c] == u + 1 <=> colour c is taken by a neighbour of u (no clearing per unit)
    stamp = np.zeros(64, dtype=np.int64)
    for i in range(n_units):
        u = order[i]
        for c in range(c_ptr[u], c_ptr[u + 1]):
            node = c_nodes[c]
            for k in range(ptr[node], ptr[node + 1]):
                w = node_unit[adj[k]]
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


def colour_units(topology, node_unit: np.ndarray, c_ptr: np.ndarray, c_nodes: np.ndarray,
                 largest_first: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """CSR of units by colour: (col_ptr, col_units), units ascending inside a colour.

    The units given by node_unit and their copies (c_ptr, c_nodes: ``UnitMap.copies``), their
    neighbours read from the mesh's node graph: the set-up colours them before building any
    unit arrays.  largest_first colours the units with the most neighbours first (stable, so
    still deterministic).  On the benchmark meshes both orders give the same number of colours
    (2D 160 000 units: 6, 3D 53 000 units: 11), so index order is the default."""
    n_units = len(c_ptr) - 1
    if largest_first:
        degree = np.add.reduceat(np.diff(topology.node_ptr)[c_nodes], c_ptr[:-1]) if n_units else c_ptr[:0]
        order = np.argsort(-degree, kind="stable").astype(np.int64)
    else:
        order = np.arange(n_units, dtype=np.int64)
    colour = greedy_colours(topology.node_ptr, topology.node_adj, np.ascontiguousarray(node_unit, dtype=np.int64),
                            order, c_ptr, c_nodes)
    n_colours = int(colour.max()) + 1 if n_units else 0
    col_ptr = np.concatenate([[0], np.cumsum(np.bincount(colour, minlength=n_colours))]).astype(np.int64)
    col_units = np.argsort(colour, kind="stable").astype(np.int64)
    return col_ptr, col_units
