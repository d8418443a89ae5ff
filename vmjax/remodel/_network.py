"""Host-side mutable network used between jitted segments: T1 exchanges and wound collapse.

The simulator keeps the topology here, as plain Python lists of faces (cells, then the wound),
and rebuilds the padded device arrays (`vmjax._topology`) after every change. Every operation
either succeeds and leaves a valid network or raises `TopologyError`; there are no status codes.
"""

from __future__ import annotations

import numpy as np

from .._topology import edge_table, topology_arrays
from ..mesh._tissue import Tissue

__all__ = ["Network", "TopologyError"]


class TopologyError(RuntimeError):
    """A topological operation could not be carried out on the network."""


class Network:
    """Mutable topology (faces as lists) plus the fixed-vertex mask and per-cell A0.

    Faces `0 .. C-1` are cells; face `C` is the wound (an empty list once it has closed).
    """

    def __init__(self, tissue: Tissue):
        self.n_cells = tissue.n_cells
        self.faces: list[list[int]] = [list(c) for c in tissue.cells] + [list(tissue.wound)]
        self.fixed = np.array(tissue.fixed, dtype=bool)
        self.A0 = np.array(tissue.A0, dtype=np.float64)
        self.n_wound_cells = tissue.n_wound_cells
        self.dead: set[int] = set()
        self._e_cap: int | None = None

    def copy(self) -> Network:
        """An independent copy (faces, fixed mask and dead set are not shared)."""
        new = Network.__new__(Network)
        new.__dict__.update(self.__dict__)
        new.faces = [list(f) for f in self.faces]
        new.fixed = self.fixed.copy()
        new.dead = set(self.dead)
        return new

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

    @property
    def wound(self) -> list[int]:
        return self.faces[self.n_cells]

    def to_tissue(self, vertices: np.ndarray) -> Tissue:
        return Tissue.create(
            np.array(vertices, dtype=np.float64),
            self.faces[: self.n_cells],
            self.wound,
            self.fixed,
            self.A0,
            self.n_wound_cells,
        )

    # -------------------------------------------------------------- topology arrays
    def arrays(self, dtype=np.float64) -> dict[str, np.ndarray]:
        """Padded arrays for the jitted code, with the T1-eligibility mask."""
        out = topology_arrays(
            self.faces, self.n_cells, self.fixed, self.A0, self._eligible, self._e_cap, dtype
        )
        if self._e_cap is None:
            self._e_cap = out["edges"].shape[0]
        return out

    def _vertex_faces(self) -> dict[int, list[int]]:
        vf: dict[int, list[int]] = {}
        for k, f in enumerate(self.faces):
            for v in f:
                vf.setdefault(v, []).append(k)
        return vf

    def _eligible(self, arrays, sizes, vf, deg) -> np.ndarray:
        """Vectorised T1 eligibility of every edge (see `_can_remodel` for the rules)."""
        ne = int(arrays["n_edges"])
        e = arrays["edges"][:ne].astype(np.int64)
        f1 = arrays["left"][:ne].astype(np.int64)
        f2 = arrays["right"][:ne].astype(np.int64)
        dummy = self.n_cells + 1
        a, b = e[:, 0], e[:, 1]
        on_rim = np.zeros(len(self.fixed), dtype=bool)
        rim = (f1 == dummy) | (f2 == dummy)
        on_rim[a[rim]] = on_rim[b[rim]] = True
        inner = ~on_rim[a] & ~on_rim[b] & ~self.fixed[a] & ~self.fixed[b]
        sz = np.append(sizes, [0, 0])
        w = self.n_cells
        collapse = inner & ((f1 == w) | (f2 == w)) & (len(self.faces[w]) == 3)
        three = (deg[a] == 3) & (deg[b] == 3)
        # The third face at each end: the sum of a vertex's three faces minus the shared two.
        ga = vf[a, :3].sum(axis=1) - f1 - f2
        gb = vf[b, :3].sum(axis=1) - f1 - f2
        t1 = inner & three & (sz[f1] > 3) & (sz[f2] > 3) & (ga != gb)
        return collapse | t1

    def _can_remodel(self, a, b, lr, vf) -> bool:
        f1, f2 = lr
        if f1 < 0 or f2 < 0 or self.fixed[a] or self.fixed[b]:
            return False
        w = self.n_cells
        if w in (f1, f2) and len(self.faces[w]) == 3:
            return True  # the wound's last triangle collapses (T2-like)
        if len(self.faces[f1]) <= 3 or len(self.faces[f2]) <= 3:
            return False  # a T1 would leave a two-sided face
        fa, fb = vf.get(a, []), vf.get(b, [])
        if len(fa) != 3 or len(fb) != 3:
            return False  # only 3-valent interior vertices exchange neighbours
        ga = [f for f in fa if f not in (f1, f2)]
        gb = [f for f in fb if f not in (f1, f2)]
        if len(ga) != 1 or len(gb) != 1 or ga[0] == gb[0]:
            return False
        return True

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
        """
        table = edge_table(self.faces)
        key = (min(a, b), max(a, b))
        if key not in table:
            raise TopologyError(f"({a}, {b}) is not an edge of the network")
        vf = self._vertex_faces()
        if not self._can_remodel(key[0], key[1], table[key], vf):
            raise TopologyError(f"a T1 is not allowed on edge {key}")
        left, right = table[key]
        u, v = key  # left face traverses u -> v
        f1, f2 = left, right
        (gu,) = [f for f in vf[u] if f not in (f1, f2)]
        (gv,) = [f for f in vf[v] if f not in (f1, f2)]
        self.faces[f1].remove(v)
        self.faces[f2].remove(u)
        fu = self.faces[gu]
        fu.insert(fu.index(u), v)
        fv = self.faces[gv]
        fv.insert(fv.index(v), u)
        xu, xv = x[u].copy(), x[v].copy()
        x[u], x[v] = t1_positions(xu, xv, l_new)
        return u, v

    def collapse_wound(self, x: np.ndarray) -> list[int]:
        """Collapse the triangular wound into one vertex at its centroid (T2-like removal).

        The cells around it each lose one side; two of the three vertices become unused.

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
        x[keep] = centre
        x[r1] = centre
        x[r2] = centre
        self.dead.update((r1, r2))
        self.fixed[r1] = self.fixed[r2] = True
        return [keep, r1, r2]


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
    n = xp.sqrt(xp.where(ok, d2, 1.0))
    dx = xp.where(ok, d[0] / n, 1.0)
    dy = xp.where(ok, d[1] / n, 0.0)
    off = xp.stack([-dy, dx]) * (0.5 * l_new)
    return m + off, m - off
