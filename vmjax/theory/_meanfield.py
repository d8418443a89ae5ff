"""Isoperimetric ratios and the mean-field free energy of the wound perimeter (Sec. 2B).

Every public function validates its arguments (see `_validate.py`) and then calls a pure,
jitted, scalar core broadcast with `jnp.vectorize`, so each is jittable, vmappable and
differentiable in every float argument.
"""

import functools
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._domains import ArgumentError
from .._util import safe_norm
from . import _validate as v
from ._model import MODEL_DEFAULTS, Model, make_model, takes_model

# ----------------------------------------------------------------------------------------------
# Scalar cores. Arguments are (..., gamma, n_cells, n_wound, rho, rho_w), all float scalars.
# With u = rho_w p_w^2 (the wound area) and D = N_C - N_W, Eq. 8 reads
#   dF/dp_W = rho_w p_W G(u) + lambda_W,
#   G(u) = -2 (N_W - u) / D - (gamma / rho) (1 - p0 sqrt(rho) sqrt(D) / sqrt(N_C - u)),
# which the threshold and regime modules reuse.
# ----------------------------------------------------------------------------------------------


def _g(u, p0, gamma, n_cells, n_wound, rho):
    d = n_cells - n_wound
    c = p0 * jnp.sqrt(rho) * jnp.sqrt(d)
    return -2.0 * (n_wound - u) / d - (gamma / rho) * (1.0 - c / jnp.sqrt(n_cells - u))


def dg_du(u, p0, gamma, n_cells, n_wound, rho):
    d = n_cells - n_wound
    c = p0 * jnp.sqrt(rho) * jnp.sqrt(d)
    return 2.0 / d + 0.5 * (gamma / rho) * c * (n_cells - u) ** -1.5


def _free_energy(p_w, p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w):
    d = n_cells - n_wound
    u = rho_w * p_w**2
    area = (n_wound - u) ** 2 / (2.0 * d)
    perimeter = gamma / (2.0 * rho) * (jnp.sqrt(n_cells - u) - p0 * jnp.sqrt(rho * d)) ** 2
    return area + perimeter + lambda_w * p_w


def free_energy_derivative_core(p_w, p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w):
    u = rho_w * p_w**2
    return rho_w * p_w * _g(u, p0, gamma, n_cells, n_wound, rho) + lambda_w


def _free_energy_second_derivative(p_w, p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w):
    del lambda_w
    u = rho_w * p_w**2
    args = (p0, gamma, n_cells, n_wound, rho)
    return rho_w * (_g(u, *args) + 2.0 * u * dg_du(u, *args))


_free_energy_v = jax.jit(jnp.vectorize(_free_energy))
_free_energy_derivative_v = jax.jit(jnp.vectorize(free_energy_derivative_core))
_free_energy_second_derivative_v = jax.jit(jnp.vectorize(_free_energy_second_derivative))


def _energy_call(core, p_w, p0, lambda_w, model: Model):
    gamma, n_cells, n_wound, rho, rho_w = model.astuple()
    p0 = v.check_p0(p0)
    lambda_w = v.check_finite("lambda_w", lambda_w)
    p_w, n_cells, rho_w = v.check_p_w(p_w, n_cells, rho_w)
    return core(p_w, p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w)


# ----------------------------------------------------------------------------------------------
# Isoperimetric ratios.
# ----------------------------------------------------------------------------------------------


def regular_polygon_rho(n: ArrayLike) -> Float[Array, "..."]:
    r"""The isoperimetric ratio $\rho = a/p^2$ of a regular $n$-gon.

    $$\rho_n = \frac{1}{4 n \tan(\pi / n)}$$

    so that $\rho^{-1/2}$ is the perimeter of the unit-area $n$-gon: 3.7224 for the hexagon,
    3.8119 for the pentagon (`docs/model.md` section 6: the paper's text writes $p^2/a$, a typo).

    **Arguments:**

    - `n`: the number of sides, at least 3 (an int, a float or an array of them).

    **Returns:**

    $\rho_n$, a float array of the shape of `n`.

    **Raises:**

    - `vmjax.ArgumentError`: if `n` is below 3 or not finite.
    """
    n = v.check_finite("n", n)
    (n,) = v.require((n,), ("n",), lambda m: m >= 3, "must be >= 3 (the number of sides)")
    return 1.0 / (4.0 * n * jnp.tan(jnp.pi / n))


def p0_crit(rho: ArrayLike | None = None) -> Float[Array, "..."]:
    r"""The critical shape index $p_{0,\mathrm{crit}} = \rho^{-1/2}$ (Sec. 2B).

    The perimeter at unit area of a cell of isoperimetric ratio $\rho$: below it a tissue of
    such cells is under perimeter tension and the wound opens at $\lambda_W = 0$
    (Eq. 10 vanishes there).

    **Arguments:**

    - `rho`: the cell isoperimetric ratio $a/p^2$; default the regular hexagon,
        $1/(8\sqrt 3)$, giving 3.7224.

    **Returns:**

    $\rho^{-1/2}$, of the shape of `rho`.

    **Raises:**

    - `vmjax.ArgumentError`: if `rho` is not in $(0, 1/(4\pi)]$.
    """
    return make_model(dict(rho=rho)).rho ** -0.5


def _cells_error(message: str) -> ArgumentError:
    return ArgumentError("cells", ArgumentError.NO_VALUE, message)


def _polygon_edges(cells: Sequence[Sequence[int]], n_vertices: int):
    if isinstance(cells, (str, bytes)):
        raise _cells_error("must be a list of vertex-index lists")
    try:
        arrays = [np.asarray(c) for c in cells]
    except TypeError:
        raise _cells_error("must be a list of vertex-index lists") from None
    if len(arrays) == 0:
        raise _cells_error("must contain at least one cell")
    cells = []
    for k, arr in enumerate(arrays):
        if arr.ndim != 1:
            raise _cells_error(f"cell {k} must be a flat list of vertex indices, got {arr!r}")
        cells.append(arr.tolist())
    starts, ends, owner = [], [], []
    for k, cell in enumerate(cells):
        if len(cell) < 3:
            raise _cells_error(f"cell {k} has {len(cell)} vertices; a polygon needs at least 3")
        for idx in cell:
            if not isinstance(idx, int) or idx < 0 or idx >= n_vertices:
                raise _cells_error(
                    f"cell {k} refers to vertex {idx!r}, not an index in [0, {n_vertices})"
                )
        starts.extend(cell)
        ends.extend(cell[1:] + cell[:1])
        owner.extend([k] * len(cell))
    return (
        np.asarray(starts, dtype=np.int32),
        np.asarray(ends, dtype=np.int32),
        np.asarray(owner, dtype=np.int32),
        len(cells),
    )


@functools.partial(jax.jit, static_argnames="n_cells")
def _areas_perimeters(x, starts, ends, owner, n_cells):
    xi, xj = x[starts], x[ends]
    cross = xi[:, 0] * xj[:, 1] - xj[:, 0] * xi[:, 1]
    area = 0.5 * jax.ops.segment_sum(cross, owner, num_segments=n_cells)
    perimeter = jax.ops.segment_sum(safe_norm(xj - xi), owner, num_segments=n_cells)
    return area, perimeter


@functools.partial(jax.jit, static_argnames="n_cells")
def _periodic_areas_perimeters(x, starts, ends, owner, first, length, n_cells):
    def minimum_image(d):
        return d - length * jnp.round(d / length)

    d = minimum_image(x[ends] - x[starts])
    w = minimum_image(x[starts] - x[first][owner])
    cross = w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]
    area = 0.5 * jax.ops.segment_sum(cross, owner, num_segments=n_cells)
    perimeter = jax.ops.segment_sum(safe_norm(d), owner, num_segments=n_cells)
    return area, perimeter


def _check_box(box) -> tuple[float, float] | None:
    if box is None:
        return None
    try:
        vals = [float(b) for b in np.asarray(box, dtype=np.float64).reshape(-1)]
    except (TypeError, ValueError, jax.errors.TracerArrayConversionError):
        vals = []
    if len(vals) != 2 or not all(np.isfinite(b) and b > 0 for b in vals):
        raise ArgumentError(
            "box", box, "must be None or (Lx, Ly), two positive numbers (static, not traced)"
        )
    return (vals[0], vals[1])


def _check_vertices(vertices) -> jax.Array:
    x = v.as_float("vertices", vertices)
    if x.ndim != 2 or x.shape[-1] != 2:
        raise ArgumentError(
            "vertices", f"an array of shape {tuple(x.shape)}", "must have shape (V, 2)"
        )
    (x,) = v.require((x,), ("vertices",), v.isfinite, "must be finite")
    return x


def _check_areas(area, x):
    # Thread the check through the vertices: the caller recomputes nothing, so return both.
    (x, area) = v.require(
        (x, area),
        ("vertices", "cell areas"),
        lambda _, a: a > 0,
        "every cell must have positive area: list its vertices counter-clockwise",
    )
    return area, x


def tissue_rho(
    vertices: Any, cells: Sequence[Sequence[int]] | None = None, *, box: Any = None
) -> Float[Array, ""]:
    r"""The isoperimetric ratio of a given tissue: the mean over cells of $a_c / p_c^2$.

    $$\rho = \frac{1}{N} \sum_c \frac{a_c}{p_c^2}$$

    with $a_c$ the shoelace area and $p_c$ the perimeter of cell $c$. This is the $\rho$ that
    `docs/model.md` section 2 uses for irregular networks (their
    $p_{0,\mathrm{crit}} = \rho^{-1/2}$, 3.768 on average in the paper). The ratio is
    scale-free, so the vertices need not be in units of $\sqrt{A_0}$.

    In a periodic box $(L_x, L_y)$ (`docs/periodic.md`) each cell is measured on its unwrapped
    outline: with $\mathrm{mi}(d) = d - L\,\mathrm{round}(d/L)$ the minimum image, its edges
    are $d_k = \mathrm{mi}(r_{k+1} - r_k)$, its vertices $w_k = \mathrm{mi}(r_k - r_0)$ relative
    to its first vertex (the same outline, since a cell spans less than half the box), and
    $a_c = \frac12 \sum_k w_k \times d_k$, $p_c = \sum_k |d_k|$.

    **Arguments:**

    - `vertices`: the vertex positions, a float array of shape `(V, 2)`; or any object with
        `.vertices` and `.cells` attributes (a `Tissue`), in which case `cells` is omitted and
        its `.box`, if it has one, is the default of `box`.
    - `cells`: the cells, a list of counter-clockwise lists of vertex indices. The wound is not
        a cell and must not be listed.
    - `box`: `None` (default: plain coordinates, a tissue with a fixed outer ring), or
        `(Lx, Ly)`, two positive numbers (static: not traced), for a periodic tissue whose
        vertices may lie anywhere (they are used modulo the box).

    **Returns:**

    A float scalar. Differentiable in `vertices` (the cells are static structure: under `jit`,
    close over them).

    **Raises:**

    - `vmjax.ArgumentError`: if the shapes are wrong, an index is out of range, a cell has
        fewer than 3 vertices, a vertex is not finite, a cell has non-positive (clockwise)
        area, or `box` is not `None` or two positive numbers.
    """
    if cells is None:
        if not (hasattr(vertices, "vertices") and hasattr(vertices, "cells")):
            raise _cells_error("is required unless the first argument has `.vertices` and `.cells`")
        if box is None:
            box = getattr(vertices, "box", None)
        vertices, cells = vertices.vertices, vertices.cells
    box = _check_box(box)
    x = _check_vertices(vertices)
    starts, ends, owner, n = _polygon_edges(cells, x.shape[0])
    if box is None:
        area, perimeter = _areas_perimeters(x, starts, ends, owner, n)
    else:
        # The first edge of each cell starts at the cell's first vertex.
        first = starts[np.r_[0, np.flatnonzero(np.diff(owner)) + 1]]
        length = jnp.asarray([box], dtype=x.dtype)  # (1, 2): broadcasts over the edges
        area, perimeter = _periodic_areas_perimeters(x, starts, ends, owner, first, length, n)
    area, x = _check_areas(area, x)
    return jnp.mean(area / perimeter**2)


def polygon_rho(polygon: Float[ArrayLike, "n 2"]) -> Float[Array, ""]:
    r"""The isoperimetric ratio $a/p^2$ of one polygon, e.g. a wound's.

    For a simulated wound this is $\rho_W$: its polygon's own ratio at $t = 0$ (`docs/model.md`
    section 5), which sets $p_W(0) = \sqrt{N_W / \rho_W}$.

    **Arguments:**

    - `polygon`: its vertices in counter-clockwise order, a float array of shape `(n, 2)`,
        $n \geq 3$.

    **Returns:**

    A float scalar in $(0, 1/(4\pi)]$.

    **Raises:**

    - `vmjax.ArgumentError`: if the shape is wrong, a vertex is not finite, or the area is not
        positive.
    """
    x = _check_vertices(polygon)
    n = x.shape[0]
    if n < 3:
        raise ArgumentError("polygon", f"{n} vertices", "must have at least 3 vertices")
    starts = np.arange(n, dtype=np.int32)
    ends = np.roll(starts, -1)
    owner = np.zeros(n, dtype=np.int32)
    area, perimeter = _areas_perimeters(x, starts, ends, owner, 1)
    area, x = _check_areas(area, x)
    return area[0] / perimeter[0] ** 2


@takes_model()
def initial_wound_perimeter(*, model: Model) -> Float[Array, "..."]:
    r"""The initial wound perimeter $p_W(0) = \sqrt{N_W / \rho_W}$ (Sec. 2B).

    The wound left by removing $N_W$ unit-area cells has area $N_W$; with its isoperimetric
    ratio $\rho_W$ its perimeter is $\sqrt{N_W/\rho_W}$.

    **Arguments:**

    MODEL_ARGS

    Only $N_W$ and $\rho_W$ enter; the others are accepted (and checked) for uniformity.

    **Returns:**

    $p_W(0)$, broadcast over the arguments.

    **Raises:**

    MODEL_RAISES
    """
    return jnp.sqrt(model.n_wound / model.rho_w)


# ----------------------------------------------------------------------------------------------
# The free energy and its derivatives.
# ----------------------------------------------------------------------------------------------


@takes_model()
def free_energy(
    p_w: ArrayLike, p0: ArrayLike, lambda_w: ArrayLike = 0.0, *, model: Model
) -> Float[Array, "..."]:
    r"""The mean-field free energy $F(p_W)$ of the wound perimeter, Eq. 6.

    All $N_C - N_W$ remaining cells are identical, of area $a$ and perimeter $p = \sqrt{a/\rho}$,
    and share the area the wound leaves: $(N_C - N_W) a + \rho_W p_W^2 = N_C$. Then

    $$F(p_W) = \frac{(N_W - \rho_W p_W^2)^2}{2 (N_C - N_W)}
      + \frac{\gamma}{2\rho} \left(\sqrt{N_C - \rho_W p_W^2}
      - p_0 \rho^{1/2} \sqrt{N_C - N_W}\right)^2 + \lambda_W p_W.$$

    $F$ is defined for negative $p_W$ too: the wound closes when $p_W$ reaches 0, and a minimum
    at $p_W < 0$ is what drives a closure (regime IIIa).

    **Arguments:**

    - `p_w`: the wound perimeter $p_W$, in units of $\sqrt{A_0}$; $\rho_W p_W^2 < N_C$.
    - `p0`: the target shape index $p_0 > 0$.
    - `lambda_w`: the wound tension $\lambda_W$ (default 0). To use the purse-string part
        instead, pass `lambda_w_from_purse_string(lambda_ps, p0, gamma=gamma)`.
    MODEL_ARGS

    All array arguments broadcast together (scalars with anything; arrays of equal rank).

    **Returns:**

    $F$, in units of $K A_0^2$.

    **Raises:**

    MODEL_RAISES
    - `vmjax.ArgumentError` also for a non-finite `lambda_w` (a number: a profile takes
        [`vmjax.theory.wound_perimeter_curve`][]), or $\rho_W p_W^2 \geq N_C$.
    """
    return _energy_call(_free_energy_v, p_w, p0, lambda_w, model)


@takes_model()
def free_energy_derivative(
    p_w: ArrayLike, p0: ArrayLike, lambda_w: ArrayLike = 0.0, *, model: Model
) -> Float[Array, "..."]:
    r"""The derivative $dF/dp_W$ of the free energy, Eq. 8.

    $$\frac{dF}{dp_W} = -\frac{2 \rho_W p_W (N_W - \rho_W p_W^2)}{N_C - N_W}
      - \frac{\gamma \rho_W p_W}{\rho}
        \left(1 - \frac{p_0 \rho^{1/2} \sqrt{N_C - N_W}}{\sqrt{N_C - \rho_W p_W^2}}\right)
      + \lambda_W,$$

    the exact derivative of Eq. 6. The mean-field dynamics is
    $\tau_p\, dp_W/dt = -dF/dp_W$ (Eq. 7).

    **Arguments:**

    As for [`vmjax.theory.free_energy`][].

    **Returns:**

    $dF/dp_W$, broadcast over the arguments.

    **Raises:**

    As for [`vmjax.theory.free_energy`][].
    """
    return _energy_call(_free_energy_derivative_v, p_w, p0, lambda_w, model)


@takes_model()
def free_energy_second_derivative(
    p_w: ArrayLike, p0: ArrayLike, lambda_w: ArrayLike = 0.0, *, model: Model
) -> Float[Array, "..."]:
    r"""The curvature $d^2F/dp_W^2$ of the free energy (the derivative of Eq. 8).

    With $u = \rho_W p_W^2$ and $dF/dp_W = \rho_W p_W G(u) + \lambda_W$,

    $$\frac{d^2F}{dp_W^2} = \rho_W \left(G(u) + 2 u G'(u)\right),\qquad
      G'(u) = \frac{2}{N_C - N_W} + \frac{\gamma p_0 \sqrt{N_C - N_W}}
      {2 \rho^{1/2} (N_C - u)^{3/2}},$$

    independent of $\lambda_W$. Its zero for $p_W > 0$ is the inflection point that sets the
    bifurcation threshold $\lambda_\mathrm{bif}$ (Eq. 11) and separates regimes II and IIIb.

    **Arguments:**

    As for [`vmjax.theory.free_energy`][] (`lambda_w` is accepted and does not enter).

    **Returns:**

    $d^2F/dp_W^2$, broadcast over the arguments.

    **Raises:**

    As for [`vmjax.theory.free_energy`][].
    """
    return _energy_call(_free_energy_second_derivative_v, p_w, p0, lambda_w, model)


# ----------------------------------------------------------------------------------------------
# The two parametrisations of the wound tension (`docs/model.md` section 6).
# ----------------------------------------------------------------------------------------------


def _gamma(gamma: ArrayLike) -> jax.Array:
    return make_model(dict(gamma=gamma)).gamma


def lambda_w_from_purse_string(
    lambda_ps: ArrayLike, p0: ArrayLike, *, gamma: ArrayLike = MODEL_DEFAULTS["gamma"]
) -> Float[Array, "..."]:
    r"""The wound tension $\lambda_W = \lambda_{ps} + \gamma p_0$ from its purse-string part.

    The wound edge carries the cells' adhesive tension $\gamma p_0$ on top of the purse string
    $\lambda_{ps}$; this is the reading under which the paper's Eq. 20 holds and a
    non-negative purse string means $\lambda_W \geq \gamma p_0$ (`docs/model.md` section 6).
    Every other function of `vmjax.theory` takes $\lambda_W$.

    **Arguments:**

    - `lambda_ps`: the purse-string part $\lambda_{ps}$.
    - `p0`: the target shape index $p_0 > 0$.
    - `gamma`: $\gamma > 0$ (default 1.429).

    **Returns:** $\lambda_W$, broadcast over the arguments.

    **Raises:**

    - `vmjax.ArgumentError`: if an argument is not finite, `gamma <= 0` or `p0 <= 0`.
    """
    return v.check_finite("lambda_ps", lambda_ps) + _gamma(gamma) * v.check_p0(p0)


def purse_string_from_lambda_w(
    lambda_w: ArrayLike, p0: ArrayLike, *, gamma: ArrayLike = MODEL_DEFAULTS["gamma"]
) -> Float[Array, "..."]:
    r"""The purse-string part $\lambda_{ps} = \lambda_W - \gamma p_0$ of the wound tension.

    The inverse of [`vmjax.theory.lambda_w_from_purse_string`][] (`docs/model.md` section 6),
    with the same arguments but `lambda_w`, the wound tension $\lambda_W$, for `lambda_ps`.

    **Returns:** $\lambda_{ps}$, broadcast over the arguments.

    **Raises:** as [`vmjax.theory.lambda_w_from_purse_string`][].
    """
    return v.check_finite("lambda_w", lambda_w) - _gamma(gamma) * v.check_p0(p0)
