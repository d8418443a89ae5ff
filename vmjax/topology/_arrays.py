"""Fixed-capacity padded arrays of a network's topology, consumed by the jitted energy.

The energy is computed on unique edges: each edge `(a, b)` (with `a < b`) knows the face on its
left (the face that traverses it as `a -> b`) and on its right (`b -> a`). Face areas and
perimeters are then two `segment_sum`s over edges. Faces are numbered: cells `0 .. C-1`, the
wound `C`, and a dummy face `C + 1` that absorbs padding and the exterior of the tissue. The
wound's own vertex cycle is kept too (`Topology.wound`), for the cheap wound measures that the
events watch.

A periodic network (`docs/periodic.md`) has four more arrays (`PERIODIC_FIELDS`; `None` in a
fixed-ring topology, whose code path is then the plain one): each edge's integer image offset
`n` (the edge `a -> b` is `r_b + n * L - r_a`), and the image of its start vertex in the
unwrapped outline of its left face and of its end vertex in that of its right face (`frame_left`,
`frame_right`), with the box `L = (Lx, Ly)`. `image_shifts` turns them into the shifts of the edge
ends that every measure of a face uses (numpy or JAX).

A T1 changes the values of these arrays, never their shapes, so it does not recompile; only an
explicit change of capacity does (as in jax-md's `partition.allocate` / `update`): `allocate`
builds the arrays of a face list at given capacities, `pad_to` widens them to a batch's.
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

#: The array fields of a `Topology`, in order (its PyTree leaves).
TOPOLOGY_FIELDS = (
    "edges",
    "left",
    "right",
    "inv_A0",
    "inv_sqrt_A0",
    "wound_scale",
    "mobile",
    "t1_ok",
    "wound",
    "star_left",
    "star_right",
    "watch_left",
    "watch_right",
)

#: The array fields of a periodic topology, after the `TOPOLOGY_FIELDS` (absent, `None`, in a
#: fixed-ring one).
PERIODIC_FIELDS = ("offsets", "frame_left", "frame_right", "box")


def topology_fields(arrays) -> tuple[str, ...]:
    """The fields of the padded `arrays` (a mapping or a `Topology`): the `TOPOLOGY_FIELDS`,
    and the `PERIODIC_FIELDS` when they hold a periodic network."""
    get = arrays.get if isinstance(arrays, dict) else lambda k: getattr(arrays, k, None)
    return TOPOLOGY_FIELDS + (PERIODIC_FIELDS if get("box") is not None else ())


class Capacity(NamedTuple):
    """Padded sizes of a topology (hashable: part of a compilation's identity).

    **Fields:** `vertices`, `edges`, `cells` and `wound` (the length of the padded wound cycle).
    `None` for `edges` or `wound` means "exactly what the network needs, at least 32 for the
    wound". `periodic`: the arrays have the `PERIODIC_FIELDS` (a periodic network's, or zeros
    for a fixed ring batched with periodic ones).
    """

    vertices: int | None = None
    edges: int | None = None
    cells: int | None = None
    wound: int | None = None
    periodic: bool = False

    def fits_wound(self, n_sides: int) -> bool:
        return self.wound is None or n_sides <= self.wound

    def grow_wound(self, n_sides: int) -> Capacity:
        """The capacity with room for a wound of `n_sides` sides (doubling: one recompile)."""
        return self._replace(wound=max(32, 2 * n_sides))


class Topology(eqx.Module):
    """Padded topology of a network (device or numpy arrays; a PyTree).

    **Fields:**

    - `edges`: `(E_cap, 2)` int32 vertex indices, `a < b`; padding rows are `(0, 0)`.
    - `left`, `right`: `(E_cap,)` int32 face on each side (dummy face `C + 1` for none).
    - `inv_A0`: `(C,)` 1 / A0 per cell; `inv_sqrt_A0`: `(C,)` 1 / sqrt(A0).
    - `wound_scale`: scalar 1 / sqrt(mean A0), the unit of the wound perimeter.
    - `mobile`: `(V,)` 1.0 for vertices that move, 0.0 for fixed or unused ones.
    - `t1_ok`: `(E_cap,)` bool, edges on which a T1 (or the wound's collapse) is allowed.
    - `wound`: `(W_cap,)` int32 the wound's vertices in order, padded by repeating the first
      (zero-length edges and zero shoelace terms); all zeros when there is no wound.
    - `star_left`, `star_right`: `(E_cap,)` the weight of the edge's start vertex (`a` for the
      left face, `b` for the right) in its face's star point (`vmjax.physics.star_margin`).
    - `watch_left`, `watch_right`: `(E_cap,)` bool, whether that face's star margin is watched.
    - `n_cells`: static number of cells C.
    - periodic networks only (`None` otherwise; `docs/periodic.md`): `offsets` `(E_cap, 2)` int32,
      the edge's integer image offset n (the edge `a -> b` is `r_b + n * box - r_a`);
      `frame_left` `(E_cap, 2)` int32, the image of `a` in the unwrapped outline of the left
      face (its corner there is `r_a + frame_left * box`); `frame_right`, the image of `b` in
      the right face's outline; `box` `(2,)` the box `(Lx, Ly)` (zeros for a fixed ring batched
      with periodic networks).
    """

    edges: Int[Array, "E 2"]
    left: Int[Array, " E"]
    right: Int[Array, " E"]
    inv_A0: Float[Array, " C"]
    inv_sqrt_A0: Float[Array, " C"]
    wound_scale: Float[Array, ""]
    mobile: Float[Array, " V"]
    t1_ok: Bool[Array, " E"]
    wound: Int[Array, " W"]
    star_left: Float[Array, " E"]
    star_right: Float[Array, " E"]
    watch_left: Bool[Array, " E"]
    watch_right: Bool[Array, " E"]
    n_cells: int = eqx.field(static=True)
    offsets: Int[Array, "E 2"] | None = None
    frame_left: Int[Array, "E 2"] | None = None
    frame_right: Int[Array, "E 2"] | None = None
    box: Float[Array, " 2"] | None = None

    @property
    def periodic(self) -> bool:
        """Whether the arrays hold image offsets (a periodic network; static)."""
        return self.box is not None

    @property
    def n_faces(self) -> int:
        """Number of segments in the face sums (cells, wound, dummy)."""
        return self.n_cells + 2

    @property
    def wound_face(self) -> int:
        return self.n_cells

    @classmethod
    def from_arrays(cls, arrays: dict, n_cells: int, device: bool = False) -> Topology:
        """A `Topology` from `allocate` output (or any mapping with the `TOPOLOGY_FIELDS`).

        With `device=False` the leaves stay numpy arrays: a jitted function transfers them in
        its own call, which avoids one dispatch per array on the host loop's hot path.
        """
        conv = jnp.asarray if device else np.asarray
        fields = topology_fields(arrays)
        return cls(**{k: conv(arrays[k]) for k in fields}, n_cells=n_cells)


def edge_table(faces: list[list[int]]) -> dict[tuple[int, int], list[int]]:
    """Map each undirected edge `(a, b)`, `a < b`, to `[left_face, right_face]` (-1 for none)."""
    table: dict[tuple[int, int], list[int]] = {}
    for k, f in enumerate(faces):
        n = len(f)
        for i in range(n):
            a, b = f[i], f[(i + 1) % n]
            key = (a, b) if a < b else (b, a)
            ent = table.get(key)
            if ent is None:
                ent = table[key] = [-1, -1]
            ent[0 if a < b else 1] = k
    return table


def wound_cycle(wound, capacity: int) -> np.ndarray:
    """The wound's vertex cycle padded to `capacity` by repeating its first vertex."""
    w = list(wound)
    if not w:
        return np.zeros(capacity, dtype=np.int32)
    if len(w) > capacity:
        raise ValueError(f"the wound has {len(w)} sides, more than its capacity {capacity}")
    return np.array(w + [w[0]] * (capacity - len(w)), dtype=np.int32)


def _directed_edges(faces: list[list[int]]):
    """Flat arrays of the directed edges `a -> b` of all faces and the face of each."""
    sizes = np.fromiter((len(f) for f in faces), dtype=np.int64, count=len(faces))
    if sizes.sum() == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z, z, sizes
    a = np.fromiter((v for f in faces for v in f), dtype=np.int64, count=int(sizes.sum()))
    face = np.repeat(np.arange(len(faces)), sizes)
    start = np.cumsum(sizes) - sizes
    pos = np.arange(a.size) - np.repeat(start, sizes)
    nxt = np.where(
        pos + 1 < np.repeat(sizes, sizes), np.arange(a.size) + 1, np.repeat(start, sizes)
    )
    return a, a[nxt], face, sizes


def image_shifts(offsets, frame_left, frame_right, box):
    r"""The image shifts of every edge's ends in the unwrapped outlines of its two faces.

    For the edge `a -> b` with image offset `n`, start frame `m_l` in its left face and end frame
    `m_r` in its right face (`Topology`), the left face's corners are `r_a + m_l L` and
    `r_b + (m_l + n) L` and the right face's are those plus `(m_r - m_l - n) L`:

        start = m_l L,    end = (m_l + n) L,    right = (m_r - m_l - n) L

    (`L` the box, per axis). Every measure of a periodic face (area, perimeter, star point)
    is taken on these corners. Numpy or JAX arrays, with any leading batch axes on all four
    (the box then `(..., 2)`).

    **Returns:** `(start, end, right)`, float arrays of the shape of `offsets` `(..., E, 2)`.
    """
    L = box[..., None, :]
    fl = frame_left.astype(L.dtype)
    n = offsets.astype(L.dtype)
    return fl * L, (fl + n) * L, (frame_right.astype(L.dtype) - fl - n) * L


def edge_corners(x: np.ndarray, arrays: dict, n: int | None = None):
    """The first `n` edges' ends at positions `x` `(V, 2)` as corners of their faces (host,
    numpy): `(a, b, ar, br)`, each `(n, 2)`, the start and end in the left face's outline and
    in the right face's (the same positions with a fixed ring; `image_shifts`). `n` defaults
    to the real edges (`arrays["n_edges"]`)."""
    n = int(arrays["n_edges"]) if n is None else n
    e = arrays["edges"][:n]
    a, b = x[e[:, 0]], x[e[:, 1]]
    if "box" not in arrays:
        return a, b, a, b
    start, end, right = image_shifts(
        arrays["offsets"][:n], arrays["frame_left"][:n], arrays["frame_right"][:n],
        np.asarray(arrays["box"], dtype=np.float64),
    )  # fmt: skip
    a, b = a + start, b + end
    return a, b, a + right, b + right


def edge_offsets(x: np.ndarray, edges: np.ndarray, box) -> np.ndarray:
    """The integer image offsets `(E, 2)` of edges `(E, 2)` (`a -> b`) at positions `x`
    `(V, 2)` in the periodic `box`, by the minimum image: `n = -round((r_b - r_a) / L)`
    (`vmjax.mesh.image_offsets`; every edge shorter than half the box)."""
    L = np.asarray(box, dtype=np.float64)
    d = x[edges[:, 1]] - x[edges[:, 0]]
    return (-np.round(d / L)).astype(np.int32)


def face_frames(n_dir: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """The frame of every directed edge's start vertex in its face's unwrapped outline: the
    sum of the offsets `n_dir` `(D, 2)` of the face's earlier edges (faces laid out one after
    the other, `sizes` long; each face's first vertex has frame 0)."""
    if n_dir.size == 0:
        return np.zeros((0, 2), dtype=np.int32)
    before = np.cumsum(n_dir, axis=0) - n_dir
    start = np.cumsum(sizes) - sizes
    base = np.repeat(before[np.minimum(start, len(n_dir) - 1)], sizes, axis=0)
    return (before - base).astype(np.int32)


def allocate(
    faces: list[list[int]],
    n_cells: int,
    fixed: np.ndarray,
    A0: np.ndarray,
    t1_ok_fn=None,
    capacity: Capacity | None = None,
    dtype=np.float64,
    star: dict | None = None,
    unwatched=frozenset(),
    box=None,
    offsets=None,
) -> dict[str, np.ndarray]:
    """Host-side construction of the padded arrays (numpy, vectorised) of a face list.

    `faces` holds the cells (indices `0 .. n_cells-1`) followed by the wound (possibly empty).
    `t1_ok_fn(arrays, face_sizes, vertex_faces, degree)`, if given, returns the T1-eligibility
    mask of the `n_edges` edges from the arrays built so far. `star` maps a face to the weights
    of its star point (one per vertex, in the face's order; default the vertex average), and
    the faces in `unwatched` have no star margin (`vmjax.topology` fold watch).

    A periodic network has its `box` `(Lx, Ly)` and `offsets`: a mapping from an edge
    `(a, b)`, `a < b`, to its integer image offset `(nx, ny)` (the edge `a -> b` is
    `r_b + n * box - r_a`), or a function of the edges `(E, 2)` that returns them `(E, 2)`.
    With `capacity.periodic` and no box (a fixed ring batched with periodic networks) the
    `PERIODIC_FIELDS` are zeros.

    **Returns:** a dict with the `TOPOLOGY_FIELDS` (and the `PERIODIC_FIELDS` of a periodic
    network) and `n_edges` (the number of real edges).

    **Raises:** `ValueError` if the network needs more edges or wound sides than `capacity`.
    """
    capacity = Capacity() if capacity is None else capacity
    a, b, face, sizes = _directed_edges(faces)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    n_v = len(fixed)
    key = lo * n_v + hi
    uniq, inv = np.unique(key, return_inverse=True)
    n_edges = uniq.size
    e_cap = n_edges if capacity.edges is None else capacity.edges
    if n_edges > e_cap:
        raise ValueError(f"network has {n_edges} edges, more than the capacity {e_cap}")
    wound = faces[n_cells] if len(faces) > n_cells else []
    w_cap = max(32, 2 * len(wound)) if capacity.wound is None else capacity.wound
    dummy = n_cells + 1
    edges = np.zeros((e_cap, 2), dtype=np.int32)
    left = np.full(e_cap, dummy, dtype=np.int32)
    right = np.full(e_cap, dummy, dtype=np.int32)
    edges[:n_edges, 0] = uniq // n_v
    edges[:n_edges, 1] = uniq % n_v
    fwd = a < b
    left[inv[fwd]] = face[fwd]
    right[inv[~fwd]] = face[~fwd]
    used = np.zeros(n_v, dtype=bool)
    used[a] = True
    A0 = np.asarray(A0, dtype=np.float64)
    # Star-point weights per directed edge (its start vertex in its face), then per side.
    w_dir = 1.0 / np.maximum(sizes, 1)[face] if face.size else np.zeros(0)
    start = np.cumsum(sizes) - sizes
    for f, w in (star or {}).items():
        w_dir[start[f] : start[f] + sizes[f]] = w
    watched = ~np.isin(face, np.fromiter(unwatched, dtype=np.int64, count=len(unwatched)))
    star_left = np.zeros(e_cap, dtype=dtype)
    star_right = np.zeros(e_cap, dtype=dtype)
    watch_left = np.zeros(e_cap, dtype=bool)
    watch_right = np.zeros(e_cap, dtype=bool)
    star_left[inv[fwd]], star_right[inv[~fwd]] = w_dir[fwd], w_dir[~fwd]
    watch_left[inv[fwd]], watch_right[inv[~fwd]] = watched[fwd], watched[~fwd]
    out = dict(
        edges=edges,
        left=left,
        right=right,
        inv_A0=(1.0 / A0).astype(dtype),
        inv_sqrt_A0=(1.0 / np.sqrt(A0)).astype(dtype),
        wound_scale=np.asarray(1.0 / np.sqrt(A0.mean()), dtype=dtype),
        mobile=(used & ~np.asarray(fixed, dtype=bool)).astype(dtype),
        t1_ok=np.zeros(e_cap, dtype=bool),
        wound=wound_cycle(wound, w_cap),
        star_left=star_left,
        star_right=star_right,
        watch_left=watch_left,
        watch_right=watch_right,
        n_edges=np.asarray(n_edges),
    )
    if box is not None or capacity.periodic:
        out.update(_periodic_arrays(edges[:n_edges], e_cap, inv, fwd, sizes, box, offsets, dtype))
    if t1_ok_fn is not None and n_edges:
        # Up to three faces per vertex (more only at non-3-valent vertices, never remodelled).
        deg = np.bincount(a, minlength=n_v)
        order = np.argsort(a, kind="stable")
        rank = np.arange(a.size) - np.repeat(np.cumsum(deg) - deg, deg)
        vf = np.full((n_v, max(3, int(deg.max()))), -1, dtype=np.int64)
        vf[a[order], rank] = face[order]
        out["t1_ok"][:n_edges] = t1_ok_fn(out, sizes, vf, deg)
    return out


def _periodic_arrays(edges, e_cap, inv, fwd, sizes, box, offsets, dtype) -> dict:
    """The `PERIODIC_FIELDS` of `allocate`: the unique edges' offsets (from `offsets`, zeros
    without a box) and their start frames in the left and right faces."""
    n_edges = len(edges)
    off = np.zeros((e_cap, 2), dtype=np.int32)
    if box is not None and n_edges:
        if callable(offsets):
            off[:n_edges] = offsets(edges)
        else:
            off[:n_edges] = [offsets[pq] for pq in map(tuple, np.asarray(edges).tolist())]
    n_dir = np.where(fwd[:, None], off[inv], -off[inv])
    frames = face_frames(n_dir, sizes)
    frame_left = np.zeros((e_cap, 2), dtype=np.int32)
    frame_right = np.zeros((e_cap, 2), dtype=np.int32)
    frame_left[inv[fwd]] = frames[fwd]
    frame_right[inv[~fwd]] = frames[~fwd]
    L = np.zeros(2) if box is None else np.asarray(box, dtype=np.float64)
    return dict(offsets=off, frame_left=frame_left, frame_right=frame_right, box=L.astype(dtype))


def pad_to(arrays: dict, n_cells: int, capacity: Capacity) -> dict:
    """Topology arrays of one network widened to a batch's `capacity` (cells and vertices).

    Cell faces keep their ids; the wound (`n_cells`) becomes `capacity.cells` and the dummy
    `capacity.cells + 1`. Padded cells have no edges and `1/A0 = 0`: they add a constant energy
    and no force. Padded vertices are immobile and on no edge. Edge and wound capacities must
    already be the batch's (`allocate` with the same `capacity`).
    """
    c = capacity.cells

    def faces(f):
        f = f.astype(np.int32)
        return np.where(f == n_cells, c, np.where(f == n_cells + 1, c + 1, f))

    def pad(v, n, fill=0):
        out = np.full((n,) + v.shape[1:], fill, dtype=v.dtype)
        out[: len(v)] = v
        return out

    return dict(
        edges=arrays["edges"],
        left=faces(arrays["left"]),
        right=faces(arrays["right"]),
        inv_A0=pad(arrays["inv_A0"], c),
        inv_sqrt_A0=pad(arrays["inv_sqrt_A0"], c),
        wound_scale=arrays["wound_scale"],
        mobile=pad(arrays["mobile"], capacity.vertices),
        t1_ok=arrays["t1_ok"],
        wound=arrays["wound"],
        star_left=arrays["star_left"],
        star_right=arrays["star_right"],
        watch_left=arrays["watch_left"],
        watch_right=arrays["watch_right"],
        **{k: arrays[k] for k in PERIODIC_FIELDS if k in arrays},
    )


def tissue_topology(tissue, dtype=np.float64, t1_ok_fn=None) -> Topology:
    """`Topology` of a host `Tissue` (no T1 eligibility unless `t1_ok_fn` is given; a periodic
    tissue's edges with their minimum-image offsets)."""
    faces = [list(c) for c in tissue.cells] + [list(tissue.wound)]
    box = tissue.box
    arrays = allocate(
        faces, tissue.n_cells, tissue.fixed, tissue.A0, t1_ok_fn, dtype=dtype, box=box,
        offsets=None if box is None else lambda e: edge_offsets(tissue.vertices, e, box),
    )  # fmt: skip
    return Topology.from_arrays(arrays, tissue.n_cells, device=True)
