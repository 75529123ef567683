"""Uniform-grid neighbour search rebuilt every substep by counting sort (hashed cells).

Cells have the size of the support radius h, so the neighbours of a particle lie in the 27 cells
around it. Cells are addressed by a linear index over the domain grid (x fastest) and hashed into a
table of ``2^k >= 2 * capacity`` buckets by the index modulo the table size (Green 2008; Teschner et
al. 2003 hash cells the same way, with a scrambling multiplier), so memory scales with the particle
count, not the domain volume. Taken modulo, the three x-neighbouring cells of a row fall in
consecutive buckets, so a query scans at most 9 contiguous runs of the sorted particles, not 27
scattered cells, and leaves out the rows and end cells that lie h or more from the particle. A
query checks each candidate's own cell index, so cells that share a bucket (those a multiple of the
table size apart) never duplicate or invent neighbours. Counting sort (Green 2008, "Particle
Simulation using CUDA"): count per bucket with atomics, exclusive prefix sum, scatter. All neighbour
loops are dynamic (no ``ti.static``).

These are ``ti.func`` building blocks; the solvers call them from their kernels, one parallel loop per
stage (count, prefix, scatter, query).
"""

import taichi as ti

from .kernels import vec3

ivec3 = ti.types.vector(3, ti.i32)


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
    """Bucket of the cell with linear index lin (the table size is a power of two)."""
    return lin & (g.num_buckets - 1)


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
def _scan(
    g: ti.template(),
    xi: vec3,
    i: ti.i32,
    k0: ti.i32,
    k1: ti.i32,
    lin_lo: ti.i32,
    lin_hi: ti.i32,
    h2: ti.f32,
    exclude_self: ti.template(),
    out: ti.template(),
    max_k: ti.template(),
    cnt: ti.i32,
) -> ti.i32:
    """Append to ``out[i, cnt:]`` the sorted entries k0..k1-1 in cells lin_lo..lin_hi within h of xi;
    returns the new count."""
    c = cnt
    for k in range(k0, k1):
        # branch-free: every candidate is written to the next free slot, which only a hit keeps (a
        # hit's branch is taken for about one candidate in six, too irregularly to predict)
        lin = g.sorted_lin[k]
        r = xi - g.sorted_x[k]
        j = g.order[k]
        hit = (lin_lo <= lin) & (lin <= lin_hi) & (r.dot(r) < h2)
        if ti.static(exclude_self):
            hit &= j != i
        out[i, ti.min(c, max_k)] = j
        c += ti.cast(hit, ti.i32)
    return c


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
    h = st.h
    h2 = h * h
    # xi's offset in its cell [m] (clamped: a particle held outside the domain counts as on its face)
    u = ti.min(ti.max(xi - (ti.Vector(st.dom_lo) + ti.cast(c, ti.f32) * h), 0.0), h)
    cnt = 0
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            cy = c[1] + dy
            cz = c[2] + dz
            # distance from xi to the row across y and z; the row is skipped when it is h or more, and
            # its left or right cell when that cell is no nearer than the reach left in x
            gy = ti.select(dy < 0, u[1], ti.select(dy > 0, h - u[1], 0.0))
            gz = ti.select(dz < 0, u[2], ti.select(dz > 0, h - u[2], 0.0))
            reach = h2 - gy * gy - gz * gz
            x_lo = ti.select((u[0] * u[0] < reach) & (c[0] > 0), c[0] - 1, c[0])
            x_hi = ti.select(((h - u[0]) * (h - u[0]) < reach) & (c[0] < st.dims[0] - 1), c[0] + 1, c[0])
            if reach > 0.0 and 0 <= cy < st.dims[1] and 0 <= cz < st.dims[2]:
                lin_lo = linear_cell(st, ti.Vector([x_lo, cy, cz]))
                lin_hi = lin_lo + x_hi - x_lo
                b_lo = bucket_of(g, lin_lo)
                b_hi = bucket_of(g, lin_hi)
                # the row's buckets: b_lo..b_hi, or b_lo..the table's end and 0..b_hi if it wraps
                wraps = b_lo > b_hi
                end = ti.select(wraps, g.starts[g.num_buckets], g.starts[b_hi + 1])
                rest = ti.select(wraps, g.starts[b_hi + 1], 0)
                cnt = _scan(g, xi, i, g.starts[b_lo], end, lin_lo, lin_hi, h2, exclude_self, out, max_k, cnt)
                cnt = _scan(g, xi, i, 0, rest, lin_lo, lin_hi, h2, exclude_self, out, max_k, cnt)
    return cnt
