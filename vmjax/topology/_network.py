"""Host-side mutable network used between jitted segments: T1 exchanges and wound collapse.

The simulator keeps the topology here, as plain Python lists of faces (cells, then the wound),
with the padded device arrays built once (`allocate`) and then updated in place: a T1 rewrites
the handful of entries it changes (three edges' ends and faces, the eligibility, star weights and
watch flags of the four faces around it, the wound's cycle), a new star point the entries of its
face; the result equals a rebuild up to the order of the edges (tested). In a periodic network
(`docs/periodic.md`) every edge keeps its integer image offset (`Network.offsets`): a T1 and the
wound's collapse compose them along the edges they replace, and the faces' frames (the images of
their corners in their unwrapped outlines) are rewritten with the faces. Every operation either
succeeds and leaves a valid network or raises `TopologyError`; there are no status codes. Which
edges may be remodelled is decided by one rule, `t1_eligible`, used both for the mask that the
jitted events watch and by `Network.t1` itself.
"""

from __future__ import annotations

import numpy as np

from .._util import safe_sqrt
from ..mesh import Tissue
from ._arrays import Capacity, allocate, edge_offsets, face_frames, wound_cycle
from ._folds import STAR_TOL, face_margins, kernel_weights, polygon_problem


class TopologyError(RuntimeError):
    """A topological operation could not be carried out on the network."""


def t1_eligible(arrays, sizes, vertex_faces, degree, fixed, n_cells: int) -> np.ndarray:
    """The rule for which edges may be remodelled, vectorised over the `n_edges` edges.

    An edge may undergo a T1 when both its ends are 3-valent interior vertices (not fixed, not
    on the outer boundary), the two faces it separates keep at least three sides afterwards,
    and the faces at its two ends differ. An edge of a triangular wound may instead collapse
    the wound (T2-like).

    **Arguments:** `arrays` from `allocate` (edges, left, right, n_edges), the face `sizes`,
    `vertex_faces` (up to three faces per vertex, -1 padded), each vertex's `degree` (number of
    faces), the `fixed` mask and the number of cells.

    **Returns:** a boolean mask over the real edges.
    """
    ne = int(arrays["n_edges"])
    e = arrays["edges"][:ne].astype(np.int64)
    f1 = arrays["left"][:ne].astype(np.int64)
    f2 = arrays["right"][:ne].astype(np.int64)
    on_rim = rim_vertices(e, f1, f2, n_cells, len(fixed))
    third = vertex_faces[:, :3].sum(axis=1)
    return _eligible(e[:, 0], e[:, 1], f1, f2, on_rim, sizes, third, degree, fixed, n_cells)


def rim_vertices(e, f1, f2, n_cells: int, n_vertices: int) -> np.ndarray:
    """Mask of the vertices on the outer boundary (an end of an edge of the dummy face)."""
    dummy = n_cells + 1
    on_rim = np.zeros(n_vertices, dtype=bool)
    rim = (f1 == dummy) | (f2 == dummy)
    on_rim[e[rim, 0]] = on_rim[e[rim, 1]] = True
    return on_rim


def _eligible(a, b, f1, f2, on_rim, sizes, face_sum, degree, fixed, n_cells: int) -> np.ndarray:
    """`t1_eligible` of edges `(a, b)` between faces `f1`, `f2`, from the rim mask, the face
    sizes, each vertex's sum of (up to three) faces and its degree."""
    inner = ~on_rim[a] & ~on_rim[b] & ~fixed[a] & ~fixed[b]
    sz = np.append(sizes, [0, 0])
    w = n_cells
    wound_sides = sz[w] if w < len(sizes) else 0
    collapse = inner & ((f1 == w) | (f2 == w)) & (wound_sides == 3)
    three = (degree[a] == 3) & (degree[b] == 3)
    # The third face at each end: the sum of a vertex's three faces minus the shared two.
    ga = face_sum[a] - f1 - f2
    gb = face_sum[b] - f1 - f2
    t1 = inner & three & (sz[f1] > 3) & (sz[f2] > 3) & (ga != gb)
    return collapse | t1


class Network:
    """Mutable topology (faces as lists) plus the fixed-vertex mask and per-cell A0.

    Faces `0 .. C-1` are cells; face `C` is the wound (an empty list once it has closed).

    A periodic network (`tissue.box` set) keeps its `box` and `offsets`, the integer image
    offset `n` of every edge `(a, b)`, `a < b` (the edge `a -> b` is `r_b + n * box - r_a`),
    taken from the tissue's minimum images and then changed only by the topology's operations:
    the positions the network is given (`t1(x, ...)`, `fold_check(x)`, ...) are those of the
    tissue moved continuously (a run's state, which is never wrapped into the box), for which
    these offsets stay right.

    **Arguments:** the starting `Tissue`, and the `capacity` of its padded arrays (by default
    the edges it has at the first `arrays()` call and a wound of at least 32 sides; the wound
    capacity doubles when a T1 makes the wound outgrow it).
    """

    def __init__(self, tissue: Tissue, capacity: Capacity | None = None):
        self.n_cells = tissue.n_cells
        self.box = tissue.box
        self.offsets: dict[tuple[int, int], tuple[int, int]] = (
            {} if tissue.box is None else _tissue_offsets(tissue)
        )
        self.faces: list[list[int]] = [list(c) for c in tissue.cells] + [list(tissue.wound)]
        self._owned_faces: set | None = None  # after a `copy`: the face lists of our own
        self.fixed = np.array(tissue.fixed, dtype=bool)
        self.A0 = np.array(tissue.A0, dtype=np.float64)
        self.n_wound_cells = tissue.n_wound_cells
        self.metadata = tissue.metadata  # immutable; passed through to every rebuilt tissue
        self.capacity = Capacity() if capacity is None else capacity
        if self.box is not None:
            self.capacity = self.capacity._replace(periodic=True)
        # The padded arrays (float64; `allocate` output), never changed once handed out: an
        # update writes a copy (`_writable`). `_cast` holds them in other precisions.
        self._arrays: dict | None = None
        self._cast: dict = {}
        # What the in-place updates need, built with the arrays: each edge's row, each
        # vertex's faces (-1 padded) and the face sizes.
        self._row: dict[tuple[int, int], int] = {}
        self._vf = np.zeros((0, 3), dtype=np.int64)
        self._sizes = np.zeros(0, dtype=np.int64)
        self._on_rim = np.zeros(0, dtype=bool)
        self._owned = False  # whether the arrays may be written (a fresh copy of our own)
        # The fold watch (`fold_check`): faces with a star point of their own, as
        # {face: (its vertices, weights)}, and faces no point makes star-shaped.
        self.star: dict[int, tuple[tuple, np.ndarray]] = {}
        self.unwatched: dict[int, tuple] = {}

    def copy(self) -> Network:
        """An independent copy (faces and fixed mask are not shared)."""
        new = Network.__new__(Network)
        new.__dict__.update(self.__dict__)
        # The face lists are shared until one side changes one (`_own_face`).
        new.faces = list(self.faces)
        new._owned_faces, self._owned_faces = set(), set()
        new.fixed = self.fixed.copy()
        new._cast = dict(self._cast)
        new._row = dict(self._row)
        new._vf = self._vf.copy()
        new._sizes = self._sizes.copy()
        new._owned = False  # the arrays are shared until either writes
        self._owned = False
        new.star = dict(self.star)
        new.unwatched = dict(self.unwatched)
        new.offsets = dict(self.offsets)
        return new

    def set_capacity(self, capacity: Capacity) -> None:
        """Pad the arrays to `capacity` from now on (e.g. a sweep's common capacity)."""
        if self.box is not None:
            capacity = capacity._replace(periodic=True)
        if capacity != self.capacity:
            self.capacity = capacity
            self._changed()

    @property
    def wound(self) -> list[int]:
        return self.faces[self.n_cells]

    def offset(self, a: int, b: int) -> np.ndarray:
        """The integer image offset of the edge `a -> b` (zeros with a fixed ring)."""
        if self.box is None:
            return np.zeros(2, dtype=np.int64)
        if a < b:
            return np.asarray(self.offsets[(a, b)], dtype=np.int64)
        return -np.asarray(self.offsets[(b, a)], dtype=np.int64)

    def outline(self, x: np.ndarray, f: int, local: bool = False) -> np.ndarray:
        """Face `f`'s corners `(n, 2)` at positions `x`: its vertices, unwrapped from the first
        by the edges' image offsets in a periodic network; there, with `local`, relative to the
        first corner (what is decided on them, e.g. a star point, then does not depend on
        where the box's origin lies)."""
        face = self.faces[f]
        xy = x[face]
        if self.box is None or not face:
            return xy
        n = np.array([self.offset(p, q) for p, q in zip(face, face[1:] + face[:1])])
        shifts = np.concatenate([[[0, 0]], np.cumsum(n[:-1], axis=0)]) * np.asarray(self.box)
        return (xy - xy[0] if local else xy) + shifts

    def wound_measures(self, x: np.ndarray) -> tuple[float, float]:
        """Wound area and perimeter (units of sqrt(mean A0)) at positions `x` (on the wound's
        unwrapped outline in a periodic network)."""
        w = self.wound
        if not w:
            return 0.0, 0.0
        if self.box is None:
            p = x[w]
            q = x[w[1:] + w[:1]]
        else:  # relative to its first corner (the area then depends on edge vectors only)
            p = self.outline(x, self.n_cells) - x[w[0]]
            q = np.roll(p, -1, axis=0)
        area = 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))
        d = q - p
        perim = float(np.sum(np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])))
        return area, perim / np.sqrt(float(np.mean(self.A0)))

    def used_vertices(self, n: int) -> np.ndarray:
        """Mask of the `n` vertices that belong to some face (the others are left-overs)."""
        used = np.zeros(n, dtype=bool)
        for f in self.faces:
            used[f] = True
        return used

    def edge_vectors(self, x: np.ndarray) -> np.ndarray:
        """The vectors `(n_edges, 2)` of the padded arrays' edges `a -> b` at positions `x`
        (with their image offsets in a periodic network)."""
        arrays = self.arrays()
        e = arrays["edges"][: int(arrays["n_edges"])]
        d = x[e[:, 1]] - x[e[:, 0]]
        if self.box is not None:
            d = d + arrays["offsets"][: len(e)] * np.asarray(self.box)
        return d

    def to_tissue(self, vertices: np.ndarray) -> Tissue:
        """The `Tissue` of the network at positions `vertices` (wrapped into the box if
        periodic)."""
        return Tissue.create(
            np.array(vertices, dtype=np.float64),
            self.faces[: self.n_cells],
            self.wound,
            self.fixed,
            self.A0,
            self.n_wound_cells,
            self.metadata,
            self.box,
        )

    # -------------------------------------------------------------- topology arrays
    def arrays(self, dtype=np.float64) -> dict[str, np.ndarray]:
        """Padded arrays for the jitted code, with the T1-eligibility mask (updated in place by
        the topology changes, as new arrays: treat them as read-only)."""
        if self._arrays is None:
            self._build()
        out = self._arrays
        self._owned = False  # handed out: the next update writes a copy
        key = np.dtype(dtype).str
        if key == np.dtype(np.float64).str:
            return out
        cast = self._cast.get(key)
        if cast is None:
            cast = self._cast[key] = {
                k: v.astype(dtype) if v.dtype.kind == "f" else v for k, v in out.items()
            }
        return cast

    def _build(self) -> None:
        """The arrays from the face lists (`allocate`), and what the in-place updates need."""
        if not self.capacity.fits_wound(len(self.wound)):
            self.capacity = self.capacity.grow_wound(len(self.wound))
        star = {f: w for f, (verts, w) in self.star.items() if tuple(self.faces[f]) == verts}
        unwatched = {f for f, verts in self.unwatched.items() if tuple(self.faces[f]) == verts}
        out = allocate(
            self.faces,
            self.n_cells,
            self.fixed,
            self.A0,
            self._eligible,
            self.capacity,
            np.float64,
            star=star,
            unwatched=unwatched,
            box=self.box,
            offsets=self.offsets,
        )
        if self.capacity.edges is None or self.capacity.wound is None:
            self.capacity = self.capacity._replace(
                edges=out["edges"].shape[0], wound=out["wound"].shape[0]
            )
        ne = int(out["n_edges"])
        e = out["edges"][:ne].astype(np.int64)
        self._row = {(int(a), int(b)): i for i, (a, b) in enumerate(e)}
        n_v = len(self.fixed)
        self._sizes = np.array([len(f) for f in self.faces], dtype=np.int64)
        deg = np.zeros(n_v, dtype=np.int64)
        for f in self.faces:
            deg[f] += 1
        self._vf = np.full((n_v, max(3, int(deg.max(initial=0)))), -1, dtype=np.int64)
        fill = np.zeros(n_v, dtype=np.int64)
        for k, f in enumerate(self.faces):
            self._vf[f, fill[f]] = k
            fill[f] += 1
        self._on_rim = rim_vertices(
            e, out["left"][:ne].astype(np.int64), out["right"][:ne], self.n_cells, n_v
        )
        self._arrays, self._cast, self._owned = out, {}, True

    def _eligible(self, arrays, sizes, vf, deg) -> np.ndarray:
        return t1_eligible(arrays, sizes, vf, deg, self.fixed, self.n_cells)

    def _changed(self) -> None:
        """A change the in-place updates do not cover (the wound's collapse, a capacity): the
        arrays are rebuilt at the next `arrays()`."""
        self._arrays, self._cast = None, {}

    def _writable(self) -> dict:
        """The arrays, as a copy of our own to update (earlier ones stay as they were)."""
        if self._arrays is None:
            self._build()
        if not self._owned:
            self._arrays = {k: v.copy() for k, v in self._arrays.items()}
            self._owned = True
        self._cast = {}
        return self._arrays

    def _own_face(self, k: int) -> list[int]:
        """Face `k`'s list, ours to change (a copy's lists are shared until then)."""
        if self._owned_faces is not None and k not in self._owned_faces:
            self.faces[k] = list(self.faces[k])
            self._owned_faces.add(k)
        return self.faces[k]

    def _face_sides(self, f: int):
        """The rows and sides (`True`: left) of face `f`'s edges, in the face's order."""
        face = self.faces[f]
        n = len(face)
        rows, left = [], []
        for i in range(n):
            a, b = face[i], face[(i + 1) % n]
            rows.append(self._row[(a, b) if a < b else (b, a)])
            left.append(a < b)
        return np.array(rows, dtype=np.int64), np.array(left, dtype=bool)

    def _refresh_faces(self, faces) -> None:
        """Rewrite the entries of `faces` (their edges' eligibility, star weights and watch
        flags, and the wound's cycle) from the face lists, as `allocate` would."""
        arr = self._writable()
        rows_all = []
        for f in sorted(set(faces)):
            if not self.faces[f]:
                continue
            rows, left = self._face_sides(f)
            rows_all.append(rows)
            key = tuple(self.faces[f])
            entry = self.star.get(f)
            w = entry[1] if entry is not None and entry[0] == key else 1.0 / len(key)
            watched = self.unwatched.get(f) != key
            w = np.broadcast_to(np.asarray(w, dtype=np.float64), rows.shape)
            arr["star_left"][rows[left]] = w[left]
            arr["star_right"][rows[~left]] = w[~left]
            arr["watch_left"][rows[left]] = watched
            arr["watch_right"][rows[~left]] = watched
            if "offsets" in arr:  # the face's frames (its first corner's is 0), as `allocate`
                n = np.where(left[:, None], arr["offsets"][rows], -arr["offsets"][rows])
                frames = face_frames(n, np.array([len(rows)]))
                arr["frame_left"][rows[left]] = frames[left]
                arr["frame_right"][rows[~left]] = frames[~left]
            if f == self.n_cells:
                arr["wound"][:] = wound_cycle(self.faces[f], len(arr["wound"]))
        if not rows_all:
            return
        rows = np.unique(np.concatenate(rows_all))
        e = arr["edges"][rows].astype(np.int64)
        f1, f2 = arr["left"][rows].astype(np.int64), arr["right"][rows].astype(np.int64)
        face_sum = self._vf[:, :3].sum(axis=1)  # as `allocate`'s vertex-face table
        deg = (self._vf >= 0).sum(axis=1)
        arr["t1_ok"][rows] = _eligible(
            e[:, 0], e[:, 1], f1, f2, self._on_rim, self._sizes, face_sum, deg, self.fixed,
            self.n_cells,
        )  # fmt: skip

    def may_remodel(self, a: int, b: int) -> bool:
        """Whether edge `(a, b)` may undergo a T1 or collapse the wound (`t1_eligible`)."""
        arr = self.arrays()
        row = self._row.get((min(a, b), max(a, b)))
        return bool(row is not None and arr["t1_ok"][row])

    # -------------------------------------------------------------- the fold watch
    def face_name(self, f: int) -> str:
        return f"cell {f}" if f < self.n_cells else "the wound"

    def fold_check(
        self, x: np.ndarray, check_unwatched: bool = True
    ) -> tuple[list[tuple[int, str]], bool]:
        """Make every face's star margin positive, or say which faces are invalid.

        A face whose margin (about its current star point) is at or below `STAR_TOL` is
        checked exactly: if it is still a simple counter-clockwise polygon with a non-empty
        kernel it gets a star point there; otherwise (it folded, turned clockwise, or is no
        longer star-shaped about any point, the onset of a fold) it is returned as
        `(face, problem)` and leaves the watch for good, to be checked exactly at every call
        instead (so that a run may go on with it, and its dynamics does not depend on when the
        checks happen). Changes update the arrays in place. With `check_unwatched=False` the
        faces out of the watch are not checked (a caller that could do nothing with their
        problems).

        **Returns:** `(problems, changed)`: the invalid faces (`[]` when the tissue is valid)
        and whether the star points changed.
        """
        margins = face_margins(x, self.arrays(), self.n_cells + 2)
        suspects = {int(f) for f in np.flatnonzero(margins[: self.n_cells + 1] <= STAR_TOL)}
        problems, changed = [], set()
        for f, verts in sorted(self.unwatched.items()):
            # Out of the watch for good (the dynamics must not depend on when this is called):
            # only checked, exactly.
            if tuple(self.faces[f]) == verts:
                problem = polygon_problem(self.outline(x, f, True)) if check_unwatched else None
                if problem is not None:
                    problems.append((f, problem))
                suspects.discard(f)
        for f in sorted(suspects):
            face = self.faces[f]
            if len(face) < 3:
                continue
            xy = self.outline(x, f, local=True)
            problem = polygon_problem(xy)
            w = kernel_weights(xy) if problem is None else None
            if problem is None and w is None:
                # Measured: every cell that lost its star shape folded within 0.02 tau_mu
                # (`docs/simulate.md`, "Invalid tissues").
                problem = "no longer star-shaped (the onset of a fold)"
            key = tuple(face)
            if problem is not None:
                problems.append((f, problem))
                if self.unwatched.get(f) != key:
                    changed.add(f)
                self.unwatched[f] = key
                self.star.pop(f, None)
            else:
                changed.add(f)
                self.star[f] = (key, w)
        if changed and self._arrays is not None:
            self._refresh_faces(changed)
        return problems, bool(changed)

    def adopt_star_weights(self, star_left: np.ndarray, star_right: np.ndarray) -> list[int]:
        """Take star points chosen elsewhere (the device's answers to the fold watch,
        `vmjax.sweeps`): `star_left`, `star_right` are the arrays' per-edge weights with some
        faces' entries changed; those faces get them as their star points (`star`).

        **Returns:** the faces whose star point changed.
        """
        arr = self.arrays()
        ne = int(arr["n_edges"])
        new_l = np.asarray(star_left[:ne], dtype=np.float64)
        new_r = np.asarray(star_right[:ne], dtype=np.float64)
        faces = set(arr["left"][:ne][new_l != arr["star_left"][:ne]].tolist())
        faces |= set(arr["right"][:ne][new_r != arr["star_right"][:ne]].tolist())
        faces = sorted(int(f) for f in faces if f <= self.n_cells)
        for f in faces:
            rows, left = self._face_sides(f)
            w = np.where(left, new_l[rows], new_r[rows])
            self.star[f] = (tuple(self.faces[f]), w)
        if faces:
            self._refresh_faces(faces)
        return faces

    # -------------------------------------------------------------- operations
    def _box_lengths(self) -> np.ndarray:
        return np.zeros(2) if self.box is None else np.asarray(self.box, dtype=np.float64)

    def _merge_offsets(self, keep: int, gone) -> None:
        """The offsets after the vertices `gone` merge into `keep` (the wound's collapse): an
        edge `r - z` becomes `keep - z`, with the offset of `keep -> r -> z`."""
        to_r = {r: self.offset(keep, r) for r in gone}
        merged = {}
        for p, q in list(self.offsets):
            if p not in gone and q not in gone:
                continue
            n = np.asarray(self.offsets.pop((p, q)), dtype=np.int64)
            r, z, n_rz = (p, q, n) if p in gone else (q, p, -n)
            if z == keep or z in gone:
                continue  # an edge of the collapsed triangle
            merged[(keep, z)] = to_r[r] + n_rz
        for (p, q), n in merged.items():
            n = n if p < q else -n
            self.offsets[(min(p, q), max(p, q))] = (int(n[0]), int(n[1]))

    def is_wound_collapse(self, a: int, b: int) -> bool:
        w = self.wound
        return len(w) == 3 and a in w and b in w

    def t1(self, x: np.ndarray, a: int, b: int, l_new: float) -> tuple[int, int]:
        """Neighbour exchange on edge (a, b), in place on the faces and on positions `x`.

        With `f1` the face traversing `u -> v` and `f2` the one traversing `v -> u`, `f1` loses
        `v`, `f2` loses `u`, and the faces at the ends of the edge gain the new edge `u - v`,
        which is perpendicular to the old one, centred at its midpoint, of length `l_new`,
        with `u` on the side of `f1`. The padded arrays are updated in place: the edge `u - v`
        separates the two faces at its ends, the edge `v - w` after `v` in `f1` becomes
        `u - w` and the edge `u - z` after `u` in `f2` becomes `v - z`; the four faces' edges
        get their eligibility, star weights (the vertex average) and watch flags anew.

        **Returns:** `(u, v)`, the vertex order used (u moves to the `f1` side).

        **Raises:** `TopologyError` if `(a, b)` is not an edge or `t1_eligible` refuses it.
        """
        arr = self.arrays()
        key = (min(a, b), max(a, b))
        row = self._row.get(key)
        if row is None:
            raise TopologyError(f"({a}, {b}) is not an edge of the network")
        if self.is_wound_collapse(*key) or not arr["t1_ok"][row]:
            raise TopologyError(f"a T1 is not allowed on edge {key}")
        u, v = key  # the left face traverses u -> v
        f1, f2 = int(arr["left"][row]), int(arr["right"][row])
        (gu,) = [int(f) for f in self._vf[u] if f >= 0 and f not in (f1, f2)]
        (gv,) = [int(f) for f in self._vf[v] if f >= 0 and f not in (f1, f2)]
        face1, face2 = self._own_face(f1), self._own_face(f2)
        w = face1[(face1.index(v) + 1) % len(face1)]  # after v in f1: v - w becomes u - w
        z = face2[(face2.index(u) + 1) % len(face2)]  # after u in f2: u - z becomes v - z
        uw, vz = (min(u, w), max(u, w)), (min(v, z), max(v, z))
        if uw in self._row or vz in self._row:
            raise TopologyError(f"a T1 on edge {key} would duplicate an edge")
        face1.remove(v)
        face2.remove(u)
        fu = self._own_face(gu)
        fu.insert(fu.index(u), v)
        fv = self._own_face(gv)
        fv.insert(fv.index(v), u)
        arr = self._writable()
        r_vw = self._row.pop((min(v, w), max(v, w)))
        r_uz = self._row.pop((min(u, z), max(u, z)))
        self._row[uw], self._row[vz] = r_vw, r_uz
        # Left is the face that traverses an edge from its smaller end: f1 goes u -> w and gv
        # w -> u; f2 goes v -> z and gu z -> v; gv goes u -> v and gu v -> u.
        for r, ends, (fwd, back) in (
            (r_vw, uw, (f1, gv) if u < w else (gv, f1)),
            (r_uz, vz, (f2, gu) if v < z else (gu, f2)),
            (row, key, (gv, gu)),
        ):
            arr["edges"][r] = ends
            arr["left"][r], arr["right"][r] = fwd, back
        shift = None
        if self.box is not None:
            # The offsets compose along the edges replaced: u -> w is u -> v -> w, v -> z is
            # v -> u -> z; u - v keeps its own (v stays in its image, below).
            n_uv = self.offset(u, v)
            n_uw, n_vz = n_uv + self.offset(v, w), self.offset(u, z) - n_uv
            for old in ((min(v, w), max(v, w)), (min(u, z), max(u, z))):
                del self.offsets[old]
            for (p, q), n, r in (((u, w), n_uw, r_vw), ((v, z), n_vz, r_uz)):
                n = n if p < q else -n
                self.offsets[(min(p, q), max(p, q))] = (int(n[0]), int(n[1]))
                arr["offsets"][r] = n
            shift = n_uv * np.asarray(self.box)
        self._vf[u][self._vf[u] == f2] = gv
        self._vf[v][self._vf[v] == f1] = gu
        self._sizes[[f1, f2]] -= 1
        self._sizes[[gu, gv]] += 1
        self._refresh_faces((f1, f2, gu, gv))
        xu, xv = x[u].copy(), x[v].copy()
        x[u], x[v] = t1_positions(xu, xv, l_new, shift)
        return u, v

    def collapse_wound(self, x: np.ndarray) -> list[int]:
        """Collapse the triangular wound into one vertex at its centroid (T2-like removal).

        The cells around it each lose one side; two of the three vertices become unused (and
        fixed, so that they take no part in the dynamics).

        **Returns:** the three vertices, the first being the one kept.
        """
        w = list(self.wound)
        if len(w) != 3:
            raise TopologyError(f"only a triangular wound collapses, this one has {len(w)} sides")
        keep, r1, r2 = w
        # Its corners in the image of `keep` (in a periodic network, across the seam too).
        shifts = [np.zeros(2, dtype=np.int64)] + [self.offset(keep, r) for r in (r1, r2)]
        corners = x[w] + np.array(shifts) * self._box_lengths()
        centre = corners.mean(axis=0)
        changed = {}
        for k in range(self.n_cells):
            f = self.faces[k]
            if r1 in f or r2 in f:
                g = [keep if v in (r1, r2) else v for v in f]
                out = [v for i, v in enumerate(g) if v != g[i - 1]]
                if len(out) < 3:
                    raise TopologyError(f"collapsing the wound would leave cell {k} two-sided")
                changed[k] = out
        # Commit only once every cell is known to stay valid: a refusal changes nothing.
        for k, out in changed.items():
            self.faces[k] = out
        if self.box is not None:
            self._merge_offsets(keep, (r1, r2))
        self.faces[self.n_cells] = []
        self._changed()
        x[keep] = centre
        x[r1] = centre
        x[r2] = centre
        self.fixed[r1] = self.fixed[r2] = True
        return [keep, r1, r2]


def remodel(net: Network, x: np.ndarray, l_min, l_new, t, events, ops) -> None:
    """Apply every pending T1 (shortest eligible edge below `l_min` first) and the wound's
    collapse, in place on `net` and the positions `x`.

    Appends `(t, kind, vertices)` to `events` and the operations performed to `ops`
    (`("t1", u, v, l_new)` or `("collapse", keep, r1, r2)`; a collapse ends the sequence).

    **Raises:** `TopologyError` if a change cannot be made or T1s do not settle.
    """
    for _ in range(10_000):
        arrays = net.arrays()
        ne = int(arrays["n_edges"])
        e = arrays["edges"][:ne]
        ok = arrays["t1_ok"][:ne]
        lengths = np.linalg.norm(net.edge_vectors(x), axis=1)
        # The event stops with the shortest edge at l_min to ~1e-10: include it.
        cand = np.flatnonzero(ok & (lengths < l_min * (1 + 1e-6)))
        if cand.size == 0:
            return
        i = cand[np.argmin(lengths[cand])]
        a, b = int(e[i, 0]), int(e[i, 1])
        if net.is_wound_collapse(a, b):
            verts = net.collapse_wound(x)
            events.append((t, "collapse", tuple(verts)))
            ops.append(("collapse", *verts))
            return
        u, v = net.t1(x, a, b, l_new)
        events.append((t, "t1", (u, v)))
        ops.append(("t1", u, v, l_new))
    raise TopologyError("T1s did not settle (more than 10000 at one time)")


def t1_positions(xu, xv, l_new, shift=None):
    """New positions of a T1's vertices: perpendicular to `v - u`, centred, `l_new` apart,
    `u` rotated a quarter turn counter-clockwise about the midpoint.

    In a periodic network `shift` is the image shift of `v` seen from `u` (the edge's offset
    times the box): the edge is `xv + shift - xu`, and `v`'s new position is returned in its
    own image (shifted back), so that its other edges keep their offsets. Works with numpy and
    with JAX arrays (the differentiable replay uses it); a zero-length edge, which has no
    direction, falls back on the x axis with finite gradients (double `where`).
    """
    if isinstance(xu, np.ndarray) and isinstance(xv, np.ndarray):
        xp = np
    else:
        import jax.numpy as xp
    if shift is not None:
        xv = xv + shift
    m = 0.5 * (xu + xv)
    d = xv - xu
    d2 = d[0] * d[0] + d[1] * d[1]
    ok = d2 > 0
    n = xp.where(ok, safe_sqrt(d2, xp), 1.0)
    dx = xp.where(ok, d[0] / n, 1.0)
    dy = xp.where(ok, d[1] / n, 0.0)
    off = xp.stack([-dy, dx]) * (0.5 * l_new)
    if shift is not None:
        return m + off, m - off - shift
    return m + off, m - off


def _tissue_offsets(tissue: Tissue) -> dict[tuple[int, int], tuple[int, int]]:
    """The integer image offsets of a periodic tissue's edges `(a, b)`, `a < b` (minimum
    images of its wrapped vertices)."""
    faces = [f for f in list(tissue.cells) + [tuple(tissue.wound)] if len(f)]
    if not faces:
        return {}
    # Every face's edges at once, as sorted unique pairs `lo * V + hi` (this runs for every
    # periodic `Network`, i.e. every `simulate`).
    start, end = [], []
    for f in faces:
        f = list(f)
        start += f
        end += f[1:] + f[:1]
    s, t = np.array(start, dtype=np.int64), np.array(end, dtype=np.int64)
    n_v = len(tissue.vertices)
    key = np.unique(np.minimum(s, t) * n_v + np.maximum(s, t))
    e = np.stack([key // n_v, key % n_v], axis=1)
    n = np.asarray(edge_offsets(tissue.vertices, e, tissue.box), dtype=np.int64)
    return dict(zip(map(tuple, e.tolist()), map(tuple, n.tolist())))
