"""The mean field's tissue: the five parameters every function of `vmjax.theory` takes.

`(gamma, n_cells, n_wound, rho, rho_w)` are defined here once: their defaults and their doc
text (`MODEL_PARAMETERS`), their validation (`make_model`) and the validated values (`Model`,
a small immutable PyTree). A public function takes them through `@takes_model()`: its body
has one keyword-only parameter `model: Model`, and its public signature (`inspect.signature`,
`help`) lists the five keywords with their defaults, as they always were.
"""

import functools
import inspect
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple, TypedDict

import equinox as eqx
import jax
from jaxtyping import ArrayLike

from .._domains import DOMAINS
from . import _validate as v


class ModelParameter(NamedTuple):
    """One parameter: its `name`, its `default` (`None`: derived), its `symbol` and `doc`."""

    name: str
    default: float | None
    symbol: str
    doc: str


#: The parameters of the mean field, in their order of the signatures (`docs/theory.md`).
MODEL_PARAMETERS: tuple[ModelParameter, ...] = (
    ModelParameter(
        "gamma",
        DOMAINS["gamma"].default,
        r"$\gamma = \Gamma/(K A_0) > 0$",
        "the perimeter stiffness",
    ),
    ModelParameter("n_cells", 225, "$N_C$", "the cells of the intact tissue"),
    ModelParameter("n_wound", 1, "$N_W$", "the removed cells, $0 < N_W < N_C$"),
    ModelParameter(
        "rho",
        None,
        r"$\rho = a/p^2$",
        r"the cell ratio (default the regular hexagon, $1/(8\sqrt 3)$)",
    ),
    ModelParameter("rho_w", None, r"$\rho_W = a_W/p_W^2$", "the wound ratio (default `rho`)"),
)
MODEL_NAMES: tuple[str, ...] = tuple(p.name for p in MODEL_PARAMETERS)
MODEL_DEFAULTS: dict[str, float | None] = {p.name: p.default for p in MODEL_PARAMETERS}


class ModelKwargs(TypedDict, total=False):
    """The model keywords, for type checkers (`**kwargs: Unpack[ModelKwargs]`)."""

    gamma: ArrayLike
    n_cells: ArrayLike
    n_wound: ArrayLike
    rho: ArrayLike | None
    rho_w: ArrayLike | None


class Model(eqx.Module):
    """The validated parameters of the mean field, float arrays (broadcastable)."""

    gamma: jax.Array
    n_cells: jax.Array
    n_wound: jax.Array
    rho: jax.Array
    rho_w: jax.Array

    def astuple(self) -> tuple[jax.Array, ...]:
        """`(gamma, n_cells, n_wound, rho, rho_w)`, the order of the scalar cores."""
        return (self.gamma, self.n_cells, self.n_wound, self.rho, self.rho_w)

    def kwargs(self) -> dict[str, jax.Array]:
        """The parameters as keywords of the public functions."""
        return dict(zip(MODEL_NAMES, self.astuple(), strict=True))


def make_model(given: Mapping[str, Any], defaults: Mapping[str, Any] | None = None) -> Model:
    """Fill in the defaults, validate and convert the model parameters.

    `rho=None` is the regular hexagon and `rho_w=None` is `rho`.

    **Raises:** `vmjax.ArgumentError` naming the parameter (see `model_raises_doc`); under
    tracing the same checks go through `equinox.error_if`.
    """
    values = {**MODEL_DEFAULTS, **(defaults or {}), **given}
    rho = v.RHO_HEXAGON if values["rho"] is None else values["rho"]
    gamma = v.check_positive("gamma", values["gamma"], "(the perimeter stiffness)")
    n_cells = v.check_finite("n_cells", values["n_cells"])
    n_wound = v.check_positive("n_wound", values["n_wound"], "(N_W)")
    n_wound, n_cells = v.require(
        (n_wound, n_cells),
        ("n_wound", "n_cells"),
        lambda nw, nc: nw < nc,
        "must be smaller than `n_cells` (N_W < N_C): the wound is made of removed cells",
    )
    rho = _check_ratio("rho", rho)
    rho_w = rho if values["rho_w"] is None else _check_ratio("rho_w", values["rho_w"])
    return Model(gamma, n_cells, n_wound, rho, rho_w)


def _check_ratio(name: str, value: Any) -> jax.Array:
    (r,) = v.require(
        (v.check_finite(name, value),),
        (name,),
        lambda r: (r > 0) & (r <= v.RHO_MAX * (1 + 1e-12)),
        f"must lie in (0, 1/(4 pi)] = (0, {v.RHO_MAX:.6f}] (an isoperimetric ratio a/p^2)",
    )
    return r


def _default_text(p: ModelParameter, default: Any) -> str:
    return "" if p.default is None and default is None else f" (default {default:g})"


def model_args_doc(defaults: Mapping[str, Any] | None = None, indent: str = "    ") -> str:
    """The **Arguments:** entries of the five parameters, with these defaults."""
    defaults = {**MODEL_DEFAULTS, **(defaults or {})}
    return "\n".join(
        f"{indent}- `{p.name}`: {p.symbol}, {p.doc}{_default_text(p, defaults[p.name])}."
        for p in MODEL_PARAMETERS
    )


_RAISES = (
    "- `vmjax.ArgumentError`: eagerly, naming the argument, if an argument is NaN or",
    "    infinite, `gamma <= 0`, `p0 <= 0`, `n_wound <= 0`, `n_wound >= n_cells`, or a",
    "    ratio lies outside $(0, 1/(4\\pi)]$. Under `jit`/`vmap`/`grad` the same checks",
    "    raise at run time through `equinox.error_if`.",
)


def model_raises_doc(indent: str = "    ") -> str:
    """The **Raises:** entry of the five parameters."""
    return "\n".join(indent + line for line in _RAISES)


def fill_doc(doc: str | None, defaults: Mapping[str, Any] | None = None) -> str | None:
    """Replace the lines `MODEL_ARGS` and `MODEL_RAISES` of a docstring by their text."""
    if doc is None:
        return None
    lines = []
    for line in doc.split("\n"):
        indent = line[: len(line) - len(line.lstrip())]
        if line.strip() == "MODEL_ARGS":
            line = model_args_doc(defaults, indent)
        elif line.strip() == "MODEL_RAISES":
            line = model_raises_doc(indent)
        lines.append(line)
    return "\n".join(lines)


def takes_model(**defaults: Any) -> Callable[[Callable], Callable]:
    """Give a function the five model keywords in place of its keyword-only `model: Model`.

    The wrapper takes `gamma`, `n_cells`, `n_wound`, `rho`, `rho_w` as keywords (with the
    defaults of `MODEL_PARAMETERS`, overridden by `defaults`), validates them with
    `make_model` and calls the function with `model=`; the other arguments pass through.
    The lines `MODEL_ARGS` and `MODEL_RAISES` of its docstring are filled in.
    """
    unknown = set(defaults) - set(MODEL_NAMES)
    assert not unknown, unknown

    def decorate(body: Callable) -> Callable:
        sig = inspect.signature(body)
        params = list(sig.parameters.values())
        at = [p.name for p in params].index("model")
        assert params[at].kind is inspect.Parameter.KEYWORD_ONLY
        full = {**MODEL_DEFAULTS, **defaults}
        annotation = {p.name: ArrayLike | None if p.default is None else ArrayLike
                      for p in MODEL_PARAMETERS}  # fmt: skip
        keywords = [
            inspect.Parameter(
                n, inspect.Parameter.KEYWORD_ONLY, default=full[n], annotation=annotation[n]
            )
            for n in MODEL_NAMES
        ]

        @functools.wraps(body)
        def wrapper(*args, **kwargs):
            given = {n: kwargs.pop(n) for n in MODEL_NAMES if n in kwargs}
            return body(*args, model=make_model(given, defaults), **kwargs)

        wrapper.__signature__ = sig.replace(parameters=params[:at] + keywords + params[at + 1 :])
        wrapper.__doc__ = fill_doc(body.__doc__, defaults)
        return wrapper

    return decorate
