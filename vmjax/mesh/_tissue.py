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

from .._domains import InputError

__all__ = ["Tissue", "Metadata", "load_tissue", "MalformedNetworkError"]

_FORMAT = "vmjax-tissue"
_FORMAT_VERSION = 1


class MalformedNetworkError(InputError):
    """A network (or a network file) violates one of the invariants checked by
    `Tissue.validate`, or cannot be read as a network."""


def _as_metadata(x) -> Metadata:
    return x if isinstance(x, Metadata) else Metadata(x)


def polygon_area(xy: np.ndarray) -> float:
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
    counter-clockwise polygon. The outer boundary is not a face; its vertices are normally fixed.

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
    ) -> Tissue:
        """Build a tissue from plain arrays; `fixed` defaults to the outer-boundary vertices,
        `A0` to the mean initial cell area and `metadata` to none."""
        vertices = np.asarray(vertices, dtype=np.float64)
        cells_t = tuple(tuple(int(i) for i in c) for c in cells)
        wound_t = tuple(int(i) for i in wound) if wound is not None else ()
        if fixed is None:
            fixed = boundary_vertices(cells_t, wound_t, len(vertices))
        fixed = np.asarray(fixed, dtype=bool)
        if A0 is None:
            areas = [polygon_area(vertices[list(c)]) for c in cells_t]
            A0 = np.full(len(cells_t), float(np.mean(areas)) if areas else 1.0)
        A0 = np.asarray(A0, dtype=np.float64).reshape(-1)
        if A0.size == 1 and len(cells_t) != 1:
            A0 = np.full(len(cells_t), float(A0[0]))
        return cls(
            vertices, cells_t, wound_t, fixed, A0, int(n_wound_cells), _as_metadata(metadata)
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

    def cell_areas(self) -> np.ndarray:
        return np.array([polygon_area(self.vertices[list(c)]) for c in self.cells])

    def cell_perimeters(self) -> np.ndarray:
        return np.array([_polygon_perimeter(self.vertices[list(c)]) for c in self.cells])

    def n_sides(self) -> np.ndarray:
        return np.array([len(c) for c in self.cells])

    def wound_area(self) -> float:
        return polygon_area(self.vertices[list(self.wound)]) if self.has_wound else 0.0

    def wound_perimeter(self) -> float:
        """Wound perimeter in units of sqrt(mean A0)."""
        if not self.has_wound:
            return 0.0
        return _polygon_perimeter(self.vertices[list(self.wound)]) / math.sqrt(
            float(np.mean(self.A0))
        )

    def centroids(self) -> np.ndarray:
        return np.array([self.vertices[list(c)].mean(axis=0) for c in self.cells])

    def with_vertices(self, vertices) -> Tissue:
        return Tissue(
            np.asarray(vertices, dtype=np.float64),
            self.cells,
            self.wound,
            self.fixed,
            self.A0,
            self.n_wound_cells,
            self.metadata,
        )

    # ---------------------------------------------------------------- I/O
    def to_dict(self) -> dict[str, Any]:
        """Plain-Python/numpy form: `vertices` (V x 2 floats), `cells` (list of CCW
        vertex-index lists), `wound` (CCW vertex-index list, empty if none), `fixed`
        (V booleans), `A0` (per cell), `n_wound_cells`, `metadata` (a plain dict)."""
        return {
            "vertices": np.array(self.vertices, dtype=np.float64),
            "cells": [list(c) for c in self.cells],
            "wound": list(self.wound),
            "fixed": np.array(self.fixed, dtype=bool),
            "A0": np.array(self.A0, dtype=np.float64),
            "n_wound_cells": int(self.n_wound_cells),
            "metadata": self.metadata.to_dict(),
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
        t = cls.create(vertices, cells, wound, fixed, A0, int(nw), meta)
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

        **Raises:** `MalformedNetworkError` naming the first violation.
        """
        faces = [("cell", k, c) for k, c in enumerate(self.cells)]
        if self.has_wound:
            faces.append(("wound", 0, self.wound))
        directed: dict[tuple[int, int], str] = {}
        for kind, k, f in faces:
            name = f"{kind} {k}" if kind == "cell" else "the wound"
            if len(f) < 3:
                raise MalformedNetworkError(f"{name} has {len(f)} vertices; a face needs >= 3")
            if len(set(f)) != len(f):
                raise MalformedNetworkError(f"{name} visits a vertex twice: {list(f)}")
            xy = self.vertices[list(f)]
            area = polygon_area(xy) if geometry else 1.0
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
