"""How stiff the dynamics is at t = 0: bounds on the largest eigenvalue of the energy's Hessian.

Explicit Euler with step `dt` is stable only while `dt * mu_max <= 2`, with `mu_max` the
largest eigenvalue of the Hessian of F over the mobile vertices; an adaptive explicit solver
needs about `mu_max * t / 2.5` steps to cover a time `t`. The Hessian is linear in the
parameters,

    H(k, gamma, p0, lambda_W) = k H_a + gamma (H_p2 - p0 H_p1) + lambda_W H_w,

with `H_a` the Hessian of sum_c 1/2 (a_c - 1)^2, `H_p2` of sum_c 1/2 p_c^2, `H_p1` of
sum_c p_c and `H_w` of the wound perimeter. Two bounds follow, both cheap per parameter point:

- an upper bound from the geometry alone (host numpy, no compilation): each cell's block has
  norm at most `k (sum_e l_e^2 / A0^2 + |a - 1| / A0) + gamma (4 n / A0 + |p - p0| 4 / (l_min
  sqrt(A0)))`, the wound's `lambda_W 4 / l_min`, and a vertex belongs to at most four faces;
- a lower bound (Rayleigh quotients `v^T H v` at the leading eigenvectors of the four parts, found
  once per tissue by power iteration on Hessian-vector products of `jax.grad`).

When the upper bound shows the run is safe, nothing is compiled; when the lower bound shows it
is not, the run fails (or is refused) before it starts, naming the parameter whose term
dominates. In between the run simply goes ahead.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..mesh import Tissue, minimum_image
from ..physics import PARAMETERS, face_geometry
from ..physics.internal import tension_bound
from ..topology import Topology, tissue_topology

#: Explicit Euler is stable while dt * mu_max <= 2.
EULER_LIMIT = 2.0
#: An explicit adaptive step covers about 2.5 / mu_max (the stability boundary of Bosh3).
ADAPTIVE_STEP = 2.5


class StiffnessBounds:
    """The bounds of one tissue, evaluated for any parameters (`upper`, `lower`)."""

    def __init__(self, tissue: Tissue):
        self.tissue = tissue
        x = tissue.vertices
        # Every cell's vertices flattened, with the previous and next vertex of each.
        sizes = np.array([len(c) for c in tissue.cells])
        flat = np.fromiter((v for c in tissue.cells for v in c), dtype=np.int64)
        cell = np.repeat(np.arange(tissue.n_cells), sizes)
        start = np.repeat(np.cumsum(sizes) - sizes, sizes)
        pos = np.arange(flat.size) - start
        nxt = flat[start + (pos + 1) % np.repeat(sizes, sizes)]
        prv = flat[start + (pos - 1) % np.repeat(sizes, sizes)]
        a0 = tissue.A0
        # Edge vectors as minimum images in a periodic tissue (unchanged with a fixed ring).
        box = tissue.box
        d = minimum_image(x[nxt] - x[flat], box)
        lengths = np.linalg.norm(d, axis=1)
        if box is None:
            area = 0.5 * np.bincount(cell, x[flat, 0] * x[nxt, 1] - x[nxt, 0] * x[flat, 1])
        else:
            area = tissue.cell_areas()
        # |grad A|^2 = sum_v |x_(v+1) - x_(v-1)|^2 / 4; |grad P|^2 = sum_v |t_(v-1) - t_v|^2;
        # |Hess A| <= 1 (shoelace), |Hess P| <= 4 / l_min (two edges per vertex, 2/l each).
        grad_a = 0.25 * np.bincount(cell, np.sum(minimum_image(x[nxt] - x[prv], box) ** 2, axis=1))
        t = d / np.maximum(lengths, 1e-300)[:, None]
        d_prev = minimum_image(x[flat] - x[prv], box)
        t_prev = d_prev / np.maximum(np.linalg.norm(d_prev, axis=1), 1e-300)[:, None]
        grad_p = np.bincount(cell, np.sum((t_prev - t) ** 2, axis=1))
        l_min = np.full(tissue.n_cells, np.inf)
        np.minimum.at(l_min, cell, lengths)
        self.alpha = grad_a / a0**2 + np.abs(area / a0 - 1.0) / a0
        self.beta = grad_p / a0
        self.delta = 4.0 / (np.maximum(l_min, 1e-12) * np.sqrt(a0))
        self.perimeter = np.bincount(cell, lengths) / np.sqrt(a0)
        # Which cells meet at each vertex: x^T H x <= sum_v |x_v|^2 sum_(c at v) |H_c|.
        from scipy.sparse import csr_matrix

        ones = np.ones(flat.size)
        incidence = csr_matrix((ones, (flat, cell)), shape=(tissue.n_vertices, tissue.n_cells))
        self.omega = 0.0
        self.on_wound = np.zeros(tissue.n_vertices, dtype=bool)
        if tissue.has_wound:
            w = x[list(tissue.wound)]
            lw = np.linalg.norm(minimum_image(np.roll(w, -1, axis=0) - w, box), axis=1)
            self.omega = 4.0 / (max(lw.min(), 1e-12) * np.sqrt(np.mean(tissue.A0)))
            self.on_wound[list(tissue.wound)] = True
        mobile = ~np.asarray(tissue.fixed)
        self.incidence = incidence[mobile]
        self.on_wound = self.on_wound[mobile]
        self._quotients = None

    def upper(self, gamma, p0, lambda_w, k=1.0) -> np.ndarray:
        """Upper bounds on mu_max for parameter rows (scalars or arrays broadcast together)."""
        g, p, lam, kk = (np.asarray(v, dtype=np.float64) for v in (gamma, p0, lambda_w, k))
        shape = np.broadcast_shapes(g.shape, p.shape, lam.shape, kk.shape)
        g, p, lam, kk = (np.broadcast_to(v, shape).reshape(-1, 1) for v in (g, p, lam, kk))
        cells = kk * self.alpha + g * (self.beta + np.abs(self.perimeter - p) * self.delta)
        per_vertex = (self.incidence @ cells.T).T  # (rows, mobile vertices)
        per_vertex += np.abs(lam) * self.omega * self.on_wound
        return per_vertex.max(axis=-1, initial=0.0).reshape(shape)

    def lower(self, gamma, p0, lambda_w, k=1.0) -> tuple[np.ndarray, np.ndarray]:
        """Lower bounds on mu_max and the parameter whose term dominates ("k", "gamma",
        "lambda_w"), for parameter rows (compiles one Hessian-vector product per tissue)."""
        if self._quotients is None:
            self._quotients = _rayleigh_quotients(self.tissue)
        q = self._quotients  # (vectors, parts): parts = area, p^2/2, p, wound
        g, p, lam, kk = (
            np.asarray(v, dtype=np.float64)[..., None] for v in (gamma, p0, lambda_w, k)
        )
        terms = np.stack(
            [kk * q[:, 0], g * (q[:, 1] - p * q[:, 2]), lam * q[:, 3]], axis=-1
        )  # (..., vectors, 3)
        total = terms.sum(axis=-1)
        best = np.argmax(total, axis=-1)
        r = np.take_along_axis(total, best[..., None], axis=-1)[..., 0]
        at = np.take_along_axis(terms, best[..., None, None], axis=-2)[..., 0, :]
        names = np.array(["k", "gamma", "lambda_w"])[np.argmax(at, axis=-1)]
        return r, names


@functools.lru_cache(maxsize=8)
def _parts_hvp(n_cells: int):
    def energy(xy, topo: Topology, c):
        """`c . (sum 1/2 (a - 1)^2, sum 1/2 p^2, sum p, p_W)`: the four parts, weighted."""
        area, perim = face_geometry(xy, topo)
        a = area[:n_cells] * topo.inv_A0
        p = perim[:n_cells] * topo.inv_sqrt_A0
        pw = perim[n_cells] * topo.wound_scale
        return (
            c[0] * 0.5 * jnp.sum((a - 1.0) ** 2)
            + c[1] * 0.5 * jnp.sum(p**2)
            + c[2] * jnp.sum(p)
            + c[3] * pw
        )

    def hvp(xy, topo, c, v):
        mask = topo.mobile[None, :]
        return jax.jvp(lambda y: jax.grad(energy)(y, topo, c), (xy,), (v * mask,))[1] * mask

    @jax.jit
    def quotients(xy, topo, key):
        eye = jnp.eye(4, dtype=xy.dtype)

        def leading(c, k):  # power iteration on one part
            v = jax.random.normal(k, xy.shape, xy.dtype) * topo.mobile[None, :]

            def step(v, _):
                w = hvp(xy, topo, c, v)
                return w / jnp.maximum(jnp.linalg.norm(w), 1e-300), None

            return jax.lax.scan(step, v / jnp.linalg.norm(v), None, length=40)[0]

        vecs = jax.lax.map(lambda a: leading(*a), (eye, jax.random.split(key, 4)))
        pairs = jax.lax.map(
            lambda a: jnp.vdot(vecs[a[0]], hvp(xy, topo, eye[a[1]], vecs[a[0]])),
            jnp.stack(jnp.meshgrid(jnp.arange(4), jnp.arange(4), indexing="ij"), -1).reshape(-1, 2),
        )
        return pairs.reshape(4, 4)

    return quotients


def _rayleigh_quotients(tissue: Tissue) -> np.ndarray:
    """`Q[i, j] = v_i^T H_j v_i` at the (unit) leading eigenvector `v_i` of each part `H_i`."""
    topo = tissue_topology(tissue)
    xy = jnp.asarray(tissue.vertices.T, dtype=jnp.float64)
    fn = _parts_hvp(tissue.n_cells)
    return np.asarray(fn(xy, topo, jax.random.key(0)), dtype=np.float64)


def stiffness_bounds(tissue: Tissue) -> StiffnessBounds:
    """The t = 0 stiffness bounds of `tissue` (see the module's docstring)."""
    return StiffnessBounds(tissue)


def _value(params, name: str) -> float:
    """A parameter's value; for a tension profile, its largest (the stiffest it makes)."""
    if name == "lambda_w":
        return tension_bound(params.lambda_w)
    return float(np.asarray(getattr(params, name)))


def stiffness_check(bounds: StiffnessBounds, params, opts) -> tuple[str, str] | None:
    """Whether a run can tell in advance that it cannot succeed, and why.

    **Returns:** `None` when it may go ahead, else `(kind, text)`: `kind` is `"dt"` (explicit
    Euler's step is at least twice its stability limit at t = 0: it diverges in a few steps) or
    `"steps"` (an adaptive solver would need more than `max_steps` steps), and `text` says how
    stiff the dynamics is and which parameter makes it so. Per-cell parameters are not checked.
    """
    if any(np.ndim(getattr(params, n)) for n in ("gamma", "p0", "k")):
        return None
    theta = tuple(_value(params, n) for n in PARAMETERS)
    with np.errstate(over="ignore", invalid="ignore"):  # huge opted-in parameters: inf
        return _stiffness_check(bounds, params, opts, theta)


def _stiffness_check(bounds, params, opts, theta):
    ub = float(bounds.upper(*theta))
    if opts.fixed_step:
        if opts.dt * ub <= EULER_LIMIT:
            return None
        lb, name = bounds.lower(*theta)
        lb, name = float(lb), str(name)
        if opts.dt * lb <= 2 * EULER_LIMIT:
            return None
        return "dt", (
            f"explicit Euler needs dt < {EULER_LIMIT / lb:.3g} here: the stiffest mode at t = 0 "
            f"relaxes at rate {lb:.3g} per tau_mu, set by {name} = {_value(params, name):g}"
        )
    if opts.t_max * ub / ADAPTIVE_STEP <= opts.max_steps:
        return None
    lb, name = bounds.lower(*theta)
    lb, name = float(lb), str(name)
    need = opts.t_max * lb / ADAPTIVE_STEP
    if need <= opts.max_steps:
        return None
    return "steps", (
        f"(it would need about {need:.3g} steps, more than max_steps = {opts.max_steps}: the "
        f"stiffest mode relaxes at rate {lb:.3g} per tau_mu, set by {name} = "
        f"{_value(params, name):g})"
    )
