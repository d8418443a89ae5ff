"""Host-side polygonal network: the `Tissue` Module, its dict/JSON form and its invariants."""

from __future__ import annotations

import copy
import json
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import equinox as eqx
import numpy as np

from .._domains import ArgumentError, InputError
from ._periodic import as_box, image_offsets, unwrap, wrap

_FORMAT = "vmjax-tissue"
_FORMAT_VERSION = 1


class MalformedNetworkError(InputError):
    """A network (or a network file) violates one of the invariants checked by
    `Tissue.validate`, or cannot be read as a network."""


def _as_metadata(x) -> Metadata:
    return x if isinstance(x, Metadata) else Metadata(x)


def _as_tissue_box(x) -> tuple[float, float] | None:
    try:
        return as_box(x)
    except ArgumentError:
        raise MalformedNetworkError(
            f"box must be None (a fixed outer ring) or [Lx, Ly], two positive numbers; got {x!r}"
        ) from None


def polygon_area(xy: np.ndarray) -> float:
    """Signed (shoelace) area of the closed polygon `xy`, positive when counter-clockwise."""
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _polygon_perimeter(xy: np.ndarray) -> float:
    return float(np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1).sum())


def _segments_intersect(p1, p2, q1, q2) -> bool:
    """Proper or touching intersection of closed segments p1p2 and q1q2."""

    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    def on_seg(a, b, c):
        return min(a[0], b[0]) <= c[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= c[1] <= max(
            a[1], b[1]
        )

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    if ((d1 > 0 > d2) or (d1 < 0 < d2)) and ((d3 > 0 > d4) or (d3 < 0 < d4)):
        return True
    if d1 == 0 and on_seg(q1, q2, p1):
        return True
    if d2 == 0 and on_seg(q1, q2, p2):
        return True
    if d3 == 0 and on_seg(p1, p2, q1):
        return True
    if d4 == 0 and on_seg(p1, p2, q2):
        return True
    return False


def polygon_is_simple(xy: np.ndarray) -> bool:
    """True if the closed polygon `xy` has no two non-adjacent edges that meet."""
    n = len(xy)
    if n < 4:
        return True
    # Bounding-box prefilter keeps this O(n^2) only in the rare overlapping pairs.
    a = xy
    b = np.roll(xy, -1, axis=0)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            if (lo[i] > hi[j]).any() or (lo[j] > hi[i]).any():
                continue
            if _segments_intersect(a[i], b[i], a[j], b[j]):
                return False
    return True


class Metadata(Mapping):
    """An immutable, hashable mapping of JSON values: where a tissue came from.

    A tissue imported from an image keeps its pixel size, its scale in pixels and the image
    label of each cell here (see `docs/images.md`); generated tissues have none. It is a static
    field of `Tissue`, so it must hash: the values are frozen into canonical JSON when it is made
    and every lookup returns a fresh copy, so changing what it returns changes nothing.

    **Arguments:** a mapping with string keys and JSON-serialisable values (or nothing).

    **Raises:** `MalformedNetworkError` if a key is not a string or a value is not JSON.
    """

    __slots__ = ("_json", "_data")

    def __init__(self, data: Mapping[str, Any] | None = None):
        data = {} if data is None else dict(data)
        for k in data:
            if not isinstance(k, str):
                raise MalformedNetworkError(f"metadata keys must be strings, got {k!r}")
        try:
            text = json.dumps(data, sort_keys=True, allow_nan=False, default=_json_default)
        except (TypeError, ValueError) as e:
            raise MalformedNetworkError(f"metadata must be JSON-serialisable: {e}") from None
        object.__setattr__(self, "_json", text)
        object.__setattr__(self, "_data", json.loads(text))

    def __setattr__(self, name, value):
        raise AttributeError("Metadata is immutable; build a new one with Metadata({...})")

    def __getitem__(self, key):
        return copy.deepcopy(self._data[key])

    def __iter__(self):
        return iter(self._data)

    def __len__(self):
        return len(self._data)

    def __hash__(self):
        return hash(self._json)

    def __eq__(self, other):
        if isinstance(other, Metadata):
            return self._json == other._json
        if isinstance(other, Mapping):
            return self._data == dict(other)
        return NotImplemented

    def __repr__(self):
        return f"Metadata({self._json})"

    def to_dict(self) -> dict[str, Any]:
        """A plain (mutable, deep-copied) dict of the entries."""
        return copy.deepcopy(self._data)

    def updated(self, **entries) -> Metadata:
        """A new `Metadata` with `entries` added or replaced."""
        return Metadata({**self._data, **entries})


def _json_default(x):
    # numpy scalars and arrays are the usual non-JSON values: store them as plain numbers.
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON-serialisable")


_NO_METADATA = Metadata()


class Tissue(eqx.Module):
    """A planar polygonal network of cells with an optional wound face (host side, numpy).

    The wound is one face of the network, the hole left by removed cells, bounded by its own
    counter-clockwise polygon. In a tissue with a fixed outer ring (`box is None`) the outer
    boundary is not a face and its vertices are normally fixed. A periodic tissue has no
    boundary at all (see below and `docs/periodic.md`).

    **Fields** (also the keys of `to_dict`):

    - `vertices`: `(V, 2)` float64 array of vertex positions, in units of sqrt(A0).
    - `cells`: tuple of cells, each a tuple of vertex indices in counter-clockwise order.
    - `wound`: tuple of vertex indices of the wound polygon (counter-clockwise), or `()` when the
      tissue has no wound (or the wound has closed).
    - `fixed`: `(V,)` bool array; fixed vertices do not move.
    - `A0`: `(C,)` float64 array, preferred area of each cell (the area unit is their mean).
    - `n_wound_cells`: number of cells that were removed to make the wound (0 if none).
    - `metadata`: a `Metadata` mapping (JSON values) of where the network came from, e.g. the
      pixel size and scale of an imported image (`from_label_image`); empty by default. It is
      kept by `make_wound`, by `simulate`'s final tissue and snapshots, and in the JSON file.
    - `box`: `None` for a tissue with a fixed outer ring (the default, and every tissue read
      from a file without a box), or `(Lx, Ly)`, the sides of a rectangular periodic box.

    **Periodic tissues** (`box = (Lx, Ly)`), the representation that every stage relies on:

    - the vertices lie in [0, Lx) x [0, Ly) (`create` and `with_vertices` wrap them there);
      nothing is fixed (`fixed` all False; only a left-over vertex, in no face, may be
      pinned); the cells are counter-clockwise vertex cycles as in
      any tissue, and every edge belongs to exactly two faces (cells or the wound);
    - the edge from vertex a to vertex b is the minimum-image vector of r_b - r_a
      (`minimum_image`): every edge is shorter than half the box along each axis, and every
      face spans less than half the box along each axis, so that vector is unambiguous;
    - a face is measured on its unwrapped outline (`outline`: its first vertex, then the
      minimum-image edge vectors added in turn): its area (shoelace), perimeter and centroid;
      the wound is a face like the others, measured the same way;
    - per edge of a face, the integer image offset n (in units of the box) with
      mi(r_b - r_a) = r_b + n * (Lx, Ly) - r_a is `offsets(face)`; 0 off the seam, a component
      +-1 across it; the offsets of a face sum to zero;
    - the faces tile the box once: their areas sum to Lx * Ly and V - E + F = 0 (a torus).

    Moving every vertex by the same vector and wrapping it into the box (`shift_origin`) gives
    the same tissue.

    Vertices referenced by no face are allowed (they are left behind when a wound collapses) and
    take no part in the dynamics.
    """

    vertices: np.ndarray
    cells: tuple = eqx.field(static=True)
    wound: tuple = eqx.field(static=True)
    fixed: np.ndarray
    A0: np.ndarray
    n_wound_cells: int = eqx.field(static=True, default=0)
    metadata: Metadata = eqx.field(static=True, default=_NO_METADATA, converter=_as_metadata)
    box: tuple[float, float] | None = eqx.field(static=True, default=None, converter=_as_tissue_box)

    def __check_init__(self):
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 2:
            raise MalformedNetworkError(
                f"vertices must have shape (V, 2), got {self.vertices.shape}"
            )
        if self.fixed.shape != (self.vertices.shape[0],):
            raise MalformedNetworkError(
                f"fixed must have one boolean per vertex ({self.vertices.shape[0]}), "
                f"got shape {self.fixed.shape}"
            )
        if self.A0.shape != (len(self.cells),):
            raise MalformedNetworkError(
                f"A0 must have one value per cell ({len(self.cells)}), got shape {self.A0.shape}"
            )

    # ---------------------------------------------------------------- construction
    @classmethod
    def create(
        cls,
        vertices,
        cells: Sequence[Sequence[int]],
        wound: Sequence[int] | None = None,
        fixed=None,
        A0=None,
        n_wound_cells: int = 0,
        metadata: Mapping[str, Any] | None = None,
        box=None,
    ) -> Tissue:
        """Build a tissue from plain arrays; `fixed` defaults to the outer-boundary vertices
        (none in a periodic tissue), `A0` to the mean initial cell area, `metadata` to none
        and `box` to `None` (a fixed outer ring). With a `box`, the vertices are wrapped into
        it (which changes no edge, see the class docstring)."""
        box = _as_tissue_box(box)
        vertices = np.asarray(vertices, dtype=np.float64)
        if box is not None and vertices.ndim == 2 and vertices.shape[1] == 2:
            vertices = wrap(vertices, box)
        cells_t = tuple(tuple(int(i) for i in c) for c in cells)
        wound_t = tuple(int(i) for i in wound) if wound is not None else ()
        if fixed is None:
            if box is None:
                fixed = boundary_vertices(cells_t, wound_t, len(vertices))
            else:
                fixed = np.zeros(len(vertices), dtype=bool)
        fixed = np.asarray(fixed, dtype=bool)
        if A0 is None:
            areas = [_face_area(_outline(vertices, c, box), box) for c in cells_t]
            A0 = np.full(len(cells_t), float(np.mean(areas)) if areas else 1.0)
        A0 = np.asarray(A0, dtype=np.float64).reshape(-1)
        if A0.size == 1 and len(cells_t) != 1:
            A0 = np.full(len(cells_t), float(A0[0]))
        return cls(
            vertices, cells_t, wound_t, fixed, A0, int(n_wound_cells), _as_metadata(metadata), box
        )

    # ---------------------------------------------------------------- properties
    @property
    def n_cells(self) -> int:
        return len(self.cells)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def has_wound(self) -> bool:
        return len(self.wound) > 0

    @property
    def is_periodic(self) -> bool:
        """True for a tissue in a periodic box (`box` is not `None`)."""
        return self.box is not None

    def outline(self, face: Sequence[int]) -> np.ndarray:
        """The `(n, 2)` outline of a face (a cell's or the wound's vertex indices), unwrapped in
        a periodic tissue (`unwrap`: from its first vertex by minimum-image edges); the vertex
        positions themselves with a fixed ring."""
        return _outline(self.vertices, face, self.box)

    def offsets(self, face: Sequence[int]) -> np.ndarray:
        """The `(n, 2)` integer image offsets of the edges of a face (`image_offsets`): for the
        edge from `face[k]` to `face[k + 1]` (the last back to `face[0]`), the n_k with
        mi(r_b - r_a) = r_b + n_k * box - r_a. All zero with a fixed ring."""
        return image_offsets(self.vertices[list(face)], self.box)

    def cell_areas(self) -> np.ndarray:
        # Locals, not methods, in the loops: an equinox bound method is a Module to build.
        x, box = self.vertices, self.box
        return np.array([_face_area(_outline(x, c, box), box) for c in self.cells])

    def cell_perimeters(self) -> np.ndarray:
        x, box = self.vertices, self.box
        return np.array([_polygon_perimeter(_outline(x, c, box)) for c in self.cells])

    def n_sides(self) -> np.ndarray:
        return np.array([len(c) for c in self.cells])

    def wound_area(self) -> float:
        return _face_area(self.outline(self.wound), self.box) if self.has_wound else 0.0

    def wound_perimeter(self) -> float:
        """Wound perimeter in units of sqrt(mean A0)."""
        if not self.has_wound:
            return 0.0
        return _polygon_perimeter(self.outline(self.wound)) / math.sqrt(float(np.mean(self.A0)))

    def centroids(self) -> np.ndarray:
        """The mean vertex of each cell, `(C, 2)`; in a periodic tissue the mean of its
        unwrapped outline, wrapped into the box."""
        x, box = self.vertices, self.box
        out = np.array([_outline(x, c, box).mean(axis=0) for c in self.cells])
        return wrap(out, box) if box is not None else out

    def with_vertices(self, vertices) -> Tissue:
        """The same network with new vertex positions (wrapped into the box if periodic)."""
        vertices = np.asarray(vertices, dtype=np.float64)
        if self.box is not None:
            vertices = wrap(vertices, self.box)
        return Tissue(
            vertices,
            self.cells,
            self.wound,
            self.fixed,
            self.A0,
            self.n_wound_cells,
            self.metadata,
            self.box,
        )

    # ---------------------------------------------------------------- I/O
    def to_dict(self) -> dict[str, Any]:
        """Plain-Python/numpy form: `vertices` (V x 2 floats), `cells` (list of CCW
        vertex-index lists), `wound` (CCW vertex-index list, empty if none), `fixed`
        (V booleans), `A0` (per cell), `n_wound_cells`, `metadata` (a plain dict), `box`
        (`None`, or `[Lx, Ly]` for a periodic tissue)."""
        return {
            "vertices": np.array(self.vertices, dtype=np.float64),
            "cells": [list(c) for c in self.cells],
            "wound": list(self.wound),
            "fixed": np.array(self.fixed, dtype=bool),
            "A0": np.array(self.A0, dtype=np.float64),
            "n_wound_cells": int(self.n_wound_cells),
            "metadata": self.metadata.to_dict(),
            "box": None if self.box is None else list(self.box),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, validate: bool = True) -> Tissue:
        """Inverse of `to_dict`; checks every invariant (see `validate`) unless told not to.

        **Raises:** `MalformedNetworkError` naming the first problem found.
        """
        if not isinstance(d, dict):
            raise MalformedNetworkError(f"a network must be a mapping, got {type(d).__name__}")
        for key in ("vertices", "cells"):
            if key not in d:
                raise MalformedNetworkError(f"network is missing the required field {key!r}")
        try:
            vertices = np.asarray(d["vertices"], dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise MalformedNetworkError(f"vertices are not an array of numbers: {e}") from None
        if vertices.ndim != 2 or vertices.shape[1] != 2 or len(vertices) == 0:
            raise MalformedNetworkError(f"vertices must have shape (V, 2), got {vertices.shape}")
        if not np.all(np.isfinite(vertices)):
            raise MalformedNetworkError("vertices contain NaN or infinite coordinates")
        nv = len(vertices)

        def _index_list(x, what):
            try:
                out = [int(i) for i in x]
                if any(float(i) != int(i) for i in x):
                    raise ValueError
            except (TypeError, ValueError):
                raise MalformedNetworkError(f"{what} is not a list of integer indices") from None
            for i in out:
                if not 0 <= i < nv:
                    raise MalformedNetworkError(
                        f"{what} refers to vertex {i}, but there are only {nv} vertices"
                    )
            return out

        if not isinstance(d["cells"], list | tuple) or len(d["cells"]) == 0:
            raise MalformedNetworkError("cells must be a non-empty list of vertex-index lists")
        cells = [_index_list(c, f"cell {k}") for k, c in enumerate(d["cells"])]
        wound = _index_list(d.get("wound") or [], "wound")
        fixed = d.get("fixed")
        if fixed is not None:
            fixed = np.asarray(fixed)
            if fixed.shape != (nv,):
                raise MalformedNetworkError(
                    f"fixed must have one boolean per vertex ({nv}), got shape {fixed.shape}"
                )
            fixed = fixed.astype(bool)
        A0 = d.get("A0")
        if A0 is not None:
            try:
                A0 = np.asarray(A0, dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                raise MalformedNetworkError("A0 is not an array of numbers") from None
            if A0.shape != (len(cells),):
                raise MalformedNetworkError(
                    f"A0 must have one value per cell ({len(cells)}), got {A0.shape[0]}"
                )
            if not np.all(np.isfinite(A0)) or np.any(A0 <= 0):
                raise MalformedNetworkError("A0 must be finite and positive for every cell")
        nw = d.get("n_wound_cells", 0) or 0
        if (
            isinstance(nw, bool)
            or not isinstance(nw, int | float)
            or not math.isfinite(nw)
            or int(nw) != nw
            or not 0 <= nw < 2**31
        ):
            raise MalformedNetworkError(f"n_wound_cells must be a non-negative integer, got {nw!r}")
        # Files written before tissues had metadata have no such key: they load with none.
        meta = d.get("metadata") or {}
        if not isinstance(meta, Mapping):
            raise MalformedNetworkError(f"metadata must be a mapping, got {type(meta).__name__}")
        # Nor a box: they are tissues with a fixed outer ring.
        box = _as_tissue_box(d.get("box"))
        t = cls.create(vertices, cells, wound, fixed, A0, int(nw), meta, box)
        if validate:
            t.validate()
        return t

    def save(self, path: str | os.PathLike) -> None:
        """Write the network as JSON (the `to_dict` fields plus a format tag)."""
        d = self.to_dict()
        payload = {
            "format": _FORMAT,
            "version": _FORMAT_VERSION,
            "vertices": d["vertices"].tolist(),
            "cells": d["cells"],
            "wound": d["wound"],
            "fixed": d["fixed"].tolist(),
            "A0": d["A0"].tolist(),
            "n_wound_cells": d["n_wound_cells"],
            "metadata": d["metadata"],
        }
        # A fixed-ring file is written as before (no key); a periodic one carries its box.
        if self.box is not None:
            payload["box"] = d["box"]
        with open(path, "w") as f:
            json.dump(payload, f)

    # ---------------------------------------------------------------- invariants
    def validate(self, geometry: bool = True) -> Tissue:
        """Check the network invariants; return `self` so calls can be chained.

        With `geometry=False` only the combinatorial invariants are checked (faces of >= 3
        distinct vertices, manifold edges, one boundary loop, Euler's formula). The geometric
        ones (counter-clockwise, simple polygons) can be lost by the dynamics itself at large
        p0, where nothing in the vertex model keeps a cell from folding over.

        - every face (cell or wound) has >= 3 distinct vertices and is a simple polygon with
          positive (counter-clockwise) area;
        - every directed edge occurs at most once, so an undirected edge belongs to one face
          (a boundary edge) or to exactly two faces traversing it in opposite directions;
        - the boundary edges form one closed loop (the outer boundary) and the referenced
          vertices, edges and faces satisfy Euler's formula V - E + F = 2 (F counts the outer face);
        - the wound does not touch the outer boundary.

        A periodic tissue (`box` set, `docs/periodic.md`) instead has:

        - finite vertices in [0, Lx) x [0, Ly), none of the faces' fixed (always checked);
        - every edge in exactly two faces, traversed in opposite directions, and
          V - E + F = 0 (a torus; F counts the cells and the wound);
        - with `geometry`: every face's unwrapped outline closes (its image offsets sum to
          zero), its edges are shorter than half the box along each axis, it spans less than
          half the box along each axis, it is simple and counter-clockwise; and the faces'
          areas sum to Lx * Ly (they tile the box once).

        **Raises:** `MalformedNetworkError` naming the first violation.
        """
        faces = [("cell", k, c) for k, c in enumerate(self.cells)]
        if self.has_wound:
            faces.append(("wound", 0, self.wound))
        if self.box is not None:
            return _validate_periodic(self, faces, geometry)
        directed, _ = _face_edges(self, faces, geometry)
        boundary = [(a, b) for (a, b) in directed if (b, a) not in directed]
        n_edges = len({(min(a, b), max(a, b)) for (a, b) in directed})
        used = {v for _, _, f in faces for v in f}
        # Boundary edges must chain into a single loop: each boundary vertex once out, once in.
        nxt: dict[int, int] = {}
        for a, b in boundary:
            if a in nxt:
                raise MalformedNetworkError(
                    f"vertex {a} is pinched: the outer boundary passes through it twice"
                )
            nxt[a] = b
        if boundary:
            start = boundary[0][0]
            seen, v = 0, start
            while True:
                v = nxt.get(v)
                seen += 1
                if v is None:
                    raise MalformedNetworkError("the outer boundary is not a closed loop")
                if v == start:
                    break
                if seen > len(boundary):
                    break
            if seen != len(boundary):
                raise MalformedNetworkError(
                    "the boundary edges form more than one loop (a hole that is not the wound, "
                    "or disconnected pieces)"
                )
        euler = len(used) - n_edges + len(faces) + 1
        if euler != 2:
            raise MalformedNetworkError(
                f"Euler characteristic V - E + F = {euler}, expected 2 for a disc-like network"
            )
        if self.has_wound:
            bverts = {a for a, _ in boundary}
            touching = bverts.intersection(self.wound)
            if touching:
                raise MalformedNetworkError(
                    f"the wound touches the outer boundary at vertices {sorted(touching)}"
                )
        if not np.all(np.isfinite(self.vertices)):
            raise MalformedNetworkError("vertices contain NaN or infinite coordinates")
        return self


def _outline(vertices: np.ndarray, face, box) -> np.ndarray:
    xy = vertices[list(face)]
    return xy if box is None else unwrap(xy, box)


def _face_area(xy: np.ndarray, box) -> float:
    # A periodic outline is measured from its first vertex: the area is then a function of the
    # minimum-image edge vectors only, the same (to round-off) wherever the origin lies.
    return polygon_area(xy) if box is None else polygon_area(xy - xy[0])


def _face_edges(t: Tissue, faces, geometry: bool) -> tuple[dict[tuple[int, int], str], float]:
    """The per-face checks (>= 3 distinct vertices; with `geometry`, counter-clockwise and
    simple, and in a periodic box the size conditions first); the directed edges of all
    faces, each checked to occur once, with the name of its face; and the faces' total area
    (with `geometry`)."""
    x, box = t.vertices, t.box
    half = None if box is None else 0.5 * np.asarray(box)
    directed: dict[tuple[int, int], str] = {}
    total = 0.0
    for kind, k, f in faces:
        name = f"{kind} {k}" if kind == "cell" else "the wound"
        if len(f) < 3:
            raise MalformedNetworkError(f"{name} has {len(f)} vertices; a face needs >= 3")
        if len(set(f)) != len(f):
            raise MalformedNetworkError(f"{name} visits a vertex twice: {list(f)}")
        xy = None
        if geometry:
            xy = x[list(f)] if box is None else _periodic_outline(x, f, box, half, name)
        area = _face_area(xy, box) if geometry else 1.0
        total += area
        if not area > 0:
            raise MalformedNetworkError(
                f"{name} is clockwise or degenerate (signed area {area:.3g}); "
                "faces must be counter-clockwise with positive area"
            )
        if geometry and not polygon_is_simple(xy):
            raise MalformedNetworkError(f"{name} is self-intersecting")
        for a, b in zip(f, f[1:] + f[:1]):
            if (a, b) in directed:
                raise MalformedNetworkError(
                    f"edge ({a}, {b}) is traversed in the same direction by "
                    f"{directed[(a, b)]} and {name}: non-manifold or inconsistently "
                    "oriented faces"
                )
            directed[(a, b)] = name
    return directed, total


def _periodic_outline(x: np.ndarray, face, box, half: np.ndarray, name: str) -> np.ndarray:
    """The unwrapped outline of a face of a periodic tissue, checked to close, with edges and a
    span under half the box along each axis."""
    xy = x[list(face)]
    raw = np.roll(xy, -1, axis=0) - xy
    n = -np.round(raw / np.asarray(box))
    if np.any(n.sum(axis=0) != 0):
        raise MalformedNetworkError(
            f"{name} winds round the periodic box (its unwrapped outline does not close)"
        )
    d = raw + n * np.asarray(box)
    long = np.flatnonzero(np.any(np.abs(d) >= half, axis=1))
    if long.size:
        a, b = face[long[0]], face[(long[0] + 1) % len(face)]
        raise MalformedNetworkError(
            f"edge ({a}, {b}) of {name} is not shorter than half the box "
            f"{_box_text(box)} along each axis"
        )
    out = np.empty_like(xy)
    out[0] = xy[0]
    out[1:] = xy[0] + np.cumsum(d[:-1], axis=0)
    span = out.max(axis=0) - out.min(axis=0)
    if np.any(span >= half):
        raise MalformedNetworkError(
            f"{name} spans {span[0]:.4g} x {span[1]:.4g}, not less than half the box "
            f"{_box_text(box)} along each axis: use a larger box"
        )
    return out


def _box_text(box) -> str:
    return f"{box[0]:.6g} x {box[1]:.6g}"


def _validate_periodic(t: Tissue, faces, geometry: bool) -> Tissue:
    """`Tissue.validate` for a tissue in a periodic box (see its docstring)."""
    Lx, Ly = t.box
    x = t.vertices
    if not np.all(np.isfinite(x)):
        raise MalformedNetworkError("vertices contain NaN or infinite coordinates")
    out = np.flatnonzero((x[:, 0] < 0) | (x[:, 0] >= Lx) | (x[:, 1] < 0) | (x[:, 1] >= Ly))
    if out.size:
        v = int(out[0])
        raise MalformedNetworkError(
            f"vertex {v} at ({x[v, 0]:.6g}, {x[v, 1]:.6g}) lies outside the periodic box "
            f"[0, {Lx:.6g}) x [0, {Ly:.6g}); wrap the vertices into it (vmjax.mesh.wrap)"
        )
    used = {v for _, _, f in faces for v in f}
    # Left-over vertices (of a collapsed wound) may be pinned: they take no part in anything.
    pinned = np.flatnonzero(t.fixed[sorted(used)]) if used else []
    if len(pinned):
        raise MalformedNetworkError(
            f"a periodic tissue has no fixed vertices, but {len(pinned)} vertices of its faces "
            "are fixed"
        )
    directed, total = _face_edges(t, faces, geometry)
    for (a, b), name in directed.items():
        if (b, a) not in directed:
            raise MalformedNetworkError(
                f"edge ({a}, {b}) belongs to {name} only: in a periodic tissue every edge "
                "is shared by two faces (there is no boundary)"
            )
    n_edges = len(directed) // 2
    euler = len(used) - n_edges + len(faces)
    if euler != 0:
        raise MalformedNetworkError(
            f"Euler characteristic V - E + F = {euler}, expected 0 for a periodic network (a torus)"
        )
    if geometry:
        if not math.isclose(total, Lx * Ly, rel_tol=1e-9):
            raise MalformedNetworkError(
                f"the faces' areas sum to {total:.10g}, not the box's {Lx * Ly:.10g}: they "
                "overlap or leave gaps"
            )
    return t


def boundary_vertices(cells, wound, n_vertices: int) -> np.ndarray:
    """Boolean mask of the vertices on outer-boundary edges (edges that belong to one face)."""
    directed = set()
    for f in list(cells) + ([tuple(wound)] if wound else []):
        for a, b in zip(f, tuple(f[1:]) + tuple(f[:1])):
            directed.add((a, b))
    mask = np.zeros(n_vertices, dtype=bool)
    for a, b in directed:
        if (b, a) not in directed:
            mask[a] = mask[b] = True
    return mask


def load_tissue(path: str | os.PathLike) -> Tissue:
    """Read a network written by `Tissue.save`, checking every invariant.

    **Raises:** `OSError` if the file cannot be read; `MalformedNetworkError` (a `ValueError`)
    if it is not a vmjax network or the network is malformed.
    """
    with open(path, "rb") as f:
        raw = f.read()
    try:
        d = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise MalformedNetworkError(
            f"{path}: not a vmjax network file (binary data, not JSON text; an image is "
            "imported with `vmjax network from-image`)"
        ) from None
    except json.JSONDecodeError as e:
        raise MalformedNetworkError(f"{path}: not a JSON network file ({e})") from None
    if not isinstance(d, dict):
        raise MalformedNetworkError(f"{path}: not a vmjax network file")
    if d.get("format", _FORMAT) != _FORMAT:
        raise MalformedNetworkError(f"{path}: unknown format {d.get('format')!r}")
    version = d.get("version", _FORMAT_VERSION)
    if version != _FORMAT_VERSION or isinstance(version, bool):
        raise MalformedNetworkError(
            f"{path}: format version {version!r}, but this vmjax reads version "
            f"{_FORMAT_VERSION} (a file written by another vmjax?)"
        )
    try:
        return Tissue.from_dict(d)
    except MalformedNetworkError as e:
        raise MalformedNetworkError(f"{path}: {e}") from None


def shift_origin(tissue: Tissue, v) -> Tissue:
    r"""The same periodic tissue seen with its origin moved to the point `v`.

    Every vertex becomes $\mathrm{wrap}(r - v)$ (`wrap`): the network, its vertex and cell
    numbering, its edges (minimum-image vectors) and so its areas, perimeters and wound are
    unchanged (to round-off), but which edges cross the seam changes. With $-v$ this is the
    translation of every vertex by $v$, wrapped into the box.

    **Arguments:**

    - `tissue`: a periodic `Tissue` (`tissue.box` set).
    - `v`: the new origin, `(x, y)` in the tissue's coordinates (any point; it need not lie in
      the box).

    **Returns:** the shifted `Tissue` (not re-validated: call `validate()` to check it).

    **Raises:** `vmjax.ArgumentError` if the tissue is not periodic or `v` is not a finite
    point.
    """
    if tissue.box is None:
        raise ArgumentError(
            "tissue",
            ArgumentError.NO_VALUE,
            "has a fixed outer ring (box None): only a periodic tissue can be seen through "
            "another origin",
        )
    try:
        point = np.asarray(v, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        point = np.zeros(0)
    if point.shape != (2,) or not np.all(np.isfinite(point)):
        raise ArgumentError("v", v, "must be a finite point (x, y)")
    return tissue.with_vertices(tissue.vertices - point)
