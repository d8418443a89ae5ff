"""Host-side mutable network used between jitted segments: T1 exchanges and wound collapse.

The simulator keeps the topology here, as plain Python lists of faces (cells, then the wound),
and rebuilds the padded device arrays (`allocate`) after every change. Every operation either
succeeds and leaves a valid network or raises `TopologyError`; there are no status codes. Which
edges may be remodelled is decided by one rule, `t1_eligible`, used both for the mask that the
jitted events watch and by `Network.t1` itself.
"""

from __future__ import annotations

import numpy as np

from .._util import safe_sqrt
from ..mesh import Tissue
from ._arrays import Capacity, allocate, edge_table
from ._folds import STAR_TOL, face_margins, kernel_weights, polygon_problem

__all__ = ["Network", "TopologyError", "t1_eligible", "t1_positions", "remodel"]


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
    dummy = n_cells + 1
    a, b = e[:, 0], e[:, 1]
    on_rim = np.zeros(len(fixed), dtype=bool)
    rim = (f1 == dummy) | (f2 == dummy)
    on_rim[a[rim]] = on_rim[b[rim]] = True
    inner = ~on_rim[a] & ~on_rim[b] & ~fixed[a] & ~fixed[b]
    sz = np.append(sizes, [0, 0])
    w = n_cells
    wound_sides = sz[w] if w < len(sizes) else 0
    collapse = inner & ((f1 == w) | (f2 == w)) & (wound_sides == 3)
    three = (degree[a] == 3) & (degree[b] == 3)
    # The third face at each end: the sum of a vertex's three faces minus the shared two.
    ga = vertex_faces[a, :3].sum(axis=1) - f1 - f2
    gb = vertex_faces[b, :3].sum(axis=1) - f1 - f2
    t1 = inner & three & (sz[f1] > 3) & (sz[f2] > 3) & (ga != gb)
    return collapse | t1


class Network:
    """Mutable topology (faces as lists) plus the fixed-vertex mask and per-cell A0.

    Faces `0 .. C-1` are cells; face `C` is the wound (an empty list once it has closed).

    **Arguments:** the starting `Tissue`, and the `capacity` of its padded arrays (by default
    the edges it has at the first `arrays()` call and a wound of at least 32 sides; the wound
    capacity doubles when a T1 makes the wound outgrow it).
    """

    def __init__(self, tissue: Tissue, capacity: Capacity | None = None):
        self.n_cells = tissue.n_cells
        self.faces: list[list[int]] = [list(c) for c in tissue.cells] + [list(tissue.wound)]
        self.fixed = np.array(tissue.fixed, dtype=bool)
        self.A0 = np.array(tissue.A0, dtype=np.float64)
        self.n_wound_cells = tissue.n_wound_cells
        self.metadata = tissue.metadata  # immutable; passed through to every rebuilt tissue
        self.capacity = Capacity() if capacity is None else capacity
        self._cache: dict = {}
        # The fold watch (`fold_check`): faces with a star point of their own, as
        # {face: (its vertices, weights)}, and faces no point makes star-shaped.
        self.star: dict[int, tuple[tuple, np.ndarray]] = {}
        self.unwatched: dict[int, tuple] = {}

    def copy(self) -> Network:
        """An independent copy (faces and fixed mask are not shared)."""
        new = Network.__new__(Network)
        new.__dict__.update(self.__dict__)
        new.faces = [list(f) for f in self.faces]
        new.fixed = self.fixed.copy()
        new._cache = dict(self._cache)
        new.star = dict(self.star)
        new.unwatched = dict(self.unwatched)
        return new

    def set_capacity(self, capacity: Capacity) -> None:
        """Pad the arrays to `capacity` from now on (e.g. a sweep's common capacity)."""
        if capacity != self.capacity:
            self.capacity = capacity
            self._cache.clear()

    @property
    def wound(self) -> list[int]:
        return self.faces[self.n_cells]

    def wound_measures(self, x: np.ndarray) -> tuple[float, float]:
        """Wound area and perimeter (units of sqrt(mean A0)) at positions `x`."""
        w = self.wound
        if not w:
            return 0.0, 0.0
        p = x[w]
        q = np.roll(p, -1, axis=0)
        area = 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))
        perim = float(np.sum(np.linalg.norm(q - p, axis=1))) / np.sqrt(float(np.mean(self.A0)))
        return area, perim

    def used_vertices(self, n: int) -> np.ndarray:
        """Mask of the `n` vertices that belong to some face (the others are left-overs)."""
        used = np.zeros(n, dtype=bool)
        for f in self.faces:
            used[f] = True
        return used

    def to_tissue(self, vertices: np.ndarray) -> Tissue:
        return Tissue.create(
            np.array(vertices, dtype=np.float64),
            self.faces[: self.n_cells],
            self.wound,
            self.fixed,
            self.A0,
            self.n_wound_cells,
            self.metadata,
        )

    # -------------------------------------------------------------- topology arrays
    def arrays(self, dtype=np.float64) -> dict[str, np.ndarray]:
        """Padded arrays for the jitted code, with the T1-eligibility mask (cached until the
        next topology change; treat them as read-only)."""
        key = np.dtype(dtype).str
        out = self._cache.get(key)
        if out is not None:
            return out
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
            dtype,
            star=star,
            unwatched=unwatched,
        )
        if self.capacity.edges is None or self.capacity.wound is None:
            self.capacity = self.capacity._replace(
                edges=out["edges"].shape[0], wound=out["wound"].shape[0]
            )
        self._cache[key] = out
        return out

    def _eligible(self, arrays, sizes, vf, deg) -> np.ndarray:
        return t1_eligible(arrays, sizes, vf, deg, self.fixed, self.n_cells)

    def _changed(self) -> None:
        self._cache.clear()

    def _vertex_faces(self) -> dict[int, list[int]]:
        vf: dict[int, list[int]] = {}
        for k, f in enumerate(self.faces):
            for v in f:
                vf.setdefault(v, []).append(k)
        return vf

    def may_remodel(self, a: int, b: int) -> bool:
        """Whether edge `(a, b)` may undergo a T1 or collapse the wound (`t1_eligible`)."""
        arr = self.arrays()
        e = arr["edges"][: int(arr["n_edges"])]
        lo, hi = min(a, b), max(a, b)
        hit = np.flatnonzero((e[:, 0] == lo) & (e[:, 1] == hi))
        return bool(hit.size and arr["t1_ok"][hit[0]])

    # -------------------------------------------------------------- the fold watch
    def face_name(self, f: int) -> str:
        return f"cell {f}" if f < self.n_cells else "the wound"

    def fold_check(self, x: np.ndarray) -> tuple[list[tuple[int, str]], bool]:
        """Make every face's star margin positive, or say which faces are invalid.

        A face whose margin (about its current star point) is at or below `STAR_TOL` is
        checked exactly: if it is still a simple counter-clockwise polygon with a non-empty
        kernel it gets a star point there; otherwise (it folded, turned clockwise, or is no
        longer star-shaped about any point, the onset of a fold) it is returned as
        `(face, problem)` and leaves the watch for good, to be checked exactly at every call
        instead (so that a run may go on with it, and its dynamics does not depend on when the
        checks happen). Changes invalidate the cached arrays.

        **Returns:** `(problems, changed)`: the invalid faces (`[]` when the tissue is valid)
        and whether the star points changed (the padded arrays must then be rebuilt).
        """
        margins = face_margins(x, self.arrays(), self.n_cells + 2)
        suspects = {int(f) for f in np.flatnonzero(margins[: self.n_cells + 1] <= STAR_TOL)}
        problems, changed = [], False
        for f, verts in sorted(self.unwatched.items()):
            # Out of the watch for good (the dynamics must not depend on when this is called):
            # only checked, exactly.
            if tuple(self.faces[f]) == verts:
                problem = polygon_problem(x[self.faces[f]])
                if problem is not None:
                    problems.append((f, problem))
                suspects.discard(f)
        for f in sorted(suspects):
            face = self.faces[f]
            if len(face) < 3:
                continue
            xy = x[face]
            problem = polygon_problem(xy)
            w = kernel_weights(xy) if problem is None else None
            if problem is None and w is None:
                # Measured: every cell that lost its star shape folded within 0.02 tau_mu
                # (`docs/simulate.md`, "Invalid tissues").
                problem = "no longer star-shaped (the onset of a fold)"
            key = tuple(face)
            if problem is not None:
                problems.append((f, problem))
                changed |= self.unwatched.get(f) != key
                self.unwatched[f] = key
                self.star.pop(f, None)
            else:
                changed = True
                self.star[f] = (key, w)
        if changed:
            self._cache.clear()
        return problems, changed

    # -------------------------------------------------------------- operations
    def is_wound_collapse(self, a: int, b: int) -> bool:
        w = self.wound
        return len(w) == 3 and a in w and b in w

    def t1(self, x: np.ndarray, a: int, b: int, l_new: float) -> tuple[int, int]:
        """Neighbour exchange on edge (a, b), in place on the faces and on positions `x`.

        With `f1` the face traversing `u -> v` and `f2` the one traversing `v -> u`, `f1` loses
        `v`, `f2` loses `u`, and the faces at the ends of the edge gain the new edge `u - v`,
        which is perpendicular to the old one, centred at its midpoint, of length `l_new`,
        with `u` on the side of `f1`.

        **Returns:** `(u, v)`, the vertex order used (u moves to the `f1` side).

        **Raises:** `TopologyError` if `(a, b)` is not an edge or `t1_eligible` refuses it.
        """
        table = edge_table(self.faces)
        key = (min(a, b), max(a, b))
        if key not in table:
            raise TopologyError(f"({a}, {b}) is not an edge of the network")
        if self.is_wound_collapse(*key) or not self.may_remodel(*key):
            raise TopologyError(f"a T1 is not allowed on edge {key}")
        vf = self._vertex_faces()
        u, v = key  # the left face traverses u -> v
        f1, f2 = table[key]
        (gu,) = [f for f in vf[u] if f not in (f1, f2)]
        (gv,) = [f for f in vf[v] if f not in (f1, f2)]
        self.faces[f1].remove(v)
        self.faces[f2].remove(u)
        fu = self.faces[gu]
        fu.insert(fu.index(u), v)
        fv = self.faces[gv]
        fv.insert(fv.index(v), u)
        self._changed()
        xu, xv = x[u].copy(), x[v].copy()
        x[u], x[v] = t1_positions(xu, xv, l_new)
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
        centre = x[w].mean(axis=0)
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
        lengths = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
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


def t1_positions(xu, xv, l_new):
    """New positions of a T1's vertices: perpendicular to `v - u`, centred, `l_new` apart,
    `u` rotated a quarter turn counter-clockwise about the midpoint.

    Works with numpy and with JAX arrays (the differentiable replay uses it); a zero-length edge,
    which has no direction, falls back on the x axis with finite gradients (double `where`).
    """
    if isinstance(xu, np.ndarray) and isinstance(xv, np.ndarray):
        xp = np
    else:
        import jax.numpy as xp
    m = 0.5 * (xu + xv)
    d = xv - xu
    d2 = d[0] * d[0] + d[1] * d[1]
    ok = d2 > 0
    n = xp.where(ok, safe_sqrt(d2, xp), 1.0)
    dx = xp.where(ok, d[0] / n, 1.0)
    dy = xp.where(ok, d[1] / n, 0.0)
    off = xp.stack([-dy, dx]) * (0.5 * l_new)
    return m + off, m - off
