"""Uniform-grid neighbour search rebuilt every substep by counting sort (hashed cells).

Cells have the size of the support radius h, so the neighbours of a particle lie in the 27 cells
around it. Cells are addressed by a linear index over the domain grid and hashed into a table of
``2^k >= 2 * capacity`` buckets (Teschner et al. 2003), so memory scales with the particle count, not
the domain volume; a query checks each candidate's own cell index, so hash collisions never duplicate
or invent neighbours. Counting sort (Green 2008, "Particle Simulation using CUDA"): count per bucket
with atomics, exclusive prefix sum, scatter. All neighbour loops are dynamic (no ``ti.static``).

These are ``ti.func`` building blocks; the solvers call them from their kernels, one parallel loop per
stage (count, prefix, scatter, query).
"""

import taichi as ti

from .kernels import vec3

ivec3 = ti.types.vector(3, ti.i32)
_HASH_MUL = 2654435761  # Knuth's multiplicative hash constant (2^32 / golden ratio)


@ti.func
def cell_of(st: ti.template(), x: vec3) -> ivec3:
    """Integer cell of position x [m], clamped into the domain grid."""
    lo = ti.Vector(st.dom_lo)
    dims = ti.Vector(st.dims)
    c = ti.cast(ti.floor((x - lo) * st.inv_cell), ti.i32)
    return ti.max(ti.min(c, dims - 1), 0)


@ti.func
def linear_cell(st: ti.template(), c: ivec3) -> ti.i32:
    return c[0] + st.dims[0] * (c[1] + st.dims[1] * c[2])


@ti.func
def bucket_of(g: ti.template(), lin: ti.i32) -> ti.i32:
    hv = ti.cast(lin, ti.u32) * ti.u32(_HASH_MUL)
    return ti.cast(hv >> ti.u32(g.shift), ti.i32)


@ti.func
def count(st: ti.template(), g: ti.template(), i: ti.i32, x: vec3):
    """Stage 1 (parallel over particles): bucket of particle i at x, and its rank in the bucket."""
    lin = linear_cell(st, cell_of(st, x))
    g.lin_of[i] = lin
    g.slot[i] = ti.atomic_add(g.counts[bucket_of(g, lin)], 1)


@ti.func
def prefix(g: ti.template(), active: ti.i32):
    """Stage 2 (call inside a one-iteration loop): exclusive prefix sum of counts; resets counts to 0."""
    acc = 0
    nb = g.num_buckets if active != 0 else 0
    for b in range(nb):
        g.starts[b] = acc
        acc += g.counts[b]
        g.counts[b] = 0
    g.starts[nb] = acc


@ti.func
def scatter(g: ti.template(), i: ti.i32, x: vec3):
    """Stage 3 (parallel over particles): place particle i (at x) in the sorted order; the sorted
    copies of cell index and position make the queries scan contiguous memory."""
    k = g.starts[bucket_of(g, g.lin_of[i])] + g.slot[i]
    g.order[k] = i
    g.sorted_lin[k] = g.lin_of[i]
    g.sorted_x[k] = x


@ti.func
def query(
    st: ti.template(),
    g: ti.template(),
    xi: vec3,
    i: ti.i32,
    exclude_self: ti.template(),
    out: ti.template(),
    max_k: ti.template(),
) -> ti.i32:
    """Stage 4: write the indices of the grid's points within h of xi into ``out[i, :]``.

    Returns the number found (may exceed ``max_k``; only ``max_k`` are stored).
    """
    c = cell_of(st, xi)
    h2 = st.h * st.h
    cnt = 0
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                cc = c + ti.Vector([dx, dy, dz])
                if 0 <= cc[0] < st.dims[0] and 0 <= cc[1] < st.dims[1] and 0 <= cc[2] < st.dims[2]:
                    lin = linear_cell(st, cc)
                    b = bucket_of(g, lin)
                    for k in range(g.starts[b], g.starts[b + 1]):
                        if g.sorted_lin[k] == lin:
                            r = xi - g.sorted_x[k]
                            if r.dot(r) < h2:
                                j = g.order[k]
                                if not (ti.static(exclude_self) and j == i):
                                    if cnt < max_k:
                                        out[i, cnt] = j
                                    cnt += 1
    return cnt
