"""All four sweep figures (Figs. 4, 5, 6a, 6b) written as PNG files, one set per group."""

import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import equinox as eqx
import numpy as np

from .._domains import DOMAINS, ArgumentError
from ._common import FAMILY_NAMES
from ._fit_figures import plot_closure_times, plot_threshold_fit
from ._fits import ThresholdFit, fit_closure_times, fit_threshold_line
from ._regime_figure import plot_sweep_diagram
from ._thresholds import (
    DECIMALS,
    GROUP_BY,
    as_table,
    closure_thresholds,
    failed_mask,
    family,
    float_column,
    group_keys,
    n_rows,
    outcome_column,
    threshold_points,
)
from ._traces_figure import plot_perimeter_traces

if TYPE_CHECKING:
    from matplotlib.axes import Axes

#: Options of the PNG encoder: zlib level 1 instead of 6 saves about 10% of a figure's
#: `savefig` for files about 8% larger (measured on these figures, `docs/sweep.md`).
PNG_OPTIONS = {"compress_level": 1}


class SweepFigures(eqx.Module):
    """What [`vmjax.analysis.sweep_figures`][] wrote and what it skipped.

    **Fields:**

    - `paths`: figure name (e.g. "regime_diagram", with a group suffix when the table holds
        several groups) to the PNG written.
    - `skipped`: figure name to a one-line reason it was not drawn; `threshold_line` (with the
        group's suffix) when the thresholds do not depend on $p_0$, so that the line
        $A (B - p_0)$ has no $B$ (the figures then show the flat line, or none).
    """

    paths: dict[str, Path]
    skipped: dict[str, str]


def _suffix(info: Mapping[str, Any]) -> str:
    parts = [f"{k}{v}" for k, v in info.items() if k != "family"] + [str(info["family"])]
    return "_" + re.sub(r"[^A-Za-z0-9._+-]+", "-", "_".join(parts))


def _run_thresholds(
    sub: Mapping[str, np.ndarray], th: Mapping[str, np.ndarray], line: ThresholdFit
) -> np.ndarray:
    """Each run's threshold: its own network's fitted line where there are several networks
    and that network has two bracketed p0; otherwise the line fitted to all."""
    p0 = float_column(sub, "p0")
    out = line(p0)
    tissues = np.unique(th["tissue"][~th["is_mean"]])
    if not np.any(th["is_mean"]) or tissues.size < 2:
        return out
    tissue = np.asarray(sub["tissue"]).astype(str)
    for name in tissues:
        rows = (th["tissue"] == name) & (th["kind"] == "bracketed")
        if np.unique(np.round(th["p0"][rows], DECIMALS)).size < 2:
            continue
        own = fit_threshold_line(
            th["p0"][rows], th["lambda_clo"][rows], th["sigma"][rows], allow_flat=True
        )
        at = tissue == name
        out[at] = own(p0[at])
    return out


def network_descriptions(table: Any, tab: Mapping[str, np.ndarray]) -> dict[str, str]:
    """How the titles name each network family of a sweep: the family's name ("hex" reads
    "hexagonal"; the placeholder `tissue-0, ...` of unnamed networks is left out), then the
    number of cells of each network (wound included) from the sweep's `config`, when `table`
    is a `SweepResult`, and the number of networks when there are several: e.g.
    "hexagonal, 225 cells", "225 cells", "Voronoi, 10 networks of 100 cells"."""
    config = getattr(table, "config", None)
    config = config if isinstance(config, Mapping) else {}
    cells: dict[str, int] = {}
    for entry in config.get("tissues") or ():
        try:
            cells[str(entry["name"])] = int(entry["n_cells"]) + int(entry.get("wound_cells", 0))
        except (KeyError, TypeError, ValueError):
            continue
    provenance = config.get("provenance")
    generator = provenance.get("network") if isinstance(provenance, Mapping) else None
    names = np.unique(np.asarray(tab["tissue"]).astype(str))
    out: dict[str, str] = {}
    for fam in sorted({family(n) for n in names}):
        members = [n for n in names if family(n) == fam]
        name = FAMILY_NAMES.get(fam, fam)
        if not name and isinstance(generator, str) and generator in FAMILY_NAMES:
            name = FAMILY_NAMES[generator]
        sizes = sorted({cells[n] for n in members if n in cells})
        size = ""
        if sizes:
            size = f"{sizes[0]}" if len(sizes) == 1 else f"{sizes[0]}-{sizes[-1]}"
            size += " cells"
        if len(members) > 1:
            size = f"{len(members)} networks" + (f" of {size}" if size else "")
        out[fam] = ", ".join(x for x in (name, size) if x)
    return out


def _pick_lambda(lam: np.ndarray, closed: np.ndarray) -> float:
    """The lambda_W whose runs are most evenly split between closing and not (ties: smallest)."""
    values = np.unique(np.round(lam, DECIMALS))
    balance = [
        min(np.mean(closed[at]), 1.0 - np.mean(closed[at]))
        for at in (np.isclose(lam, v, rtol=0, atol=1e-9) for v in values)
    ]
    return float(values[int(np.argmax(balance))])


def sweep_figures(
    table: Any,
    t: Any = None,
    perimeter: Any = None,
    out_dir: str | Path = "figures",
    *,
    dpi: int = 150,
    group_by: Sequence[str] = GROUP_BY,
    theory: bool = True,
    theory_kwargs: Mapping[str, Any] | None = None,
    max_traces: int = 8,
    threshold_offset: bool = False,
    network: str | Mapping[str, str] | None = None,
) -> SweepFigures:
    r"""Write the four sweep figures of the paper (Figs. 4, 5, 6a, 6b) as PNG files.

    `regime_diagram.png` ([`vmjax.analysis.plot_sweep_diagram`][]), `perimeter_traces.png`
    (`plot_perimeter_traces`), `threshold_fit.png` (`plot_threshold_fit`) and
    `closure_times.png` (`plot_closure_times`). The closure times are pooled over $p_0$, each
    run at $\delta = \lambda_W - \lambda_\mathrm{clo}(p_0)$ on the fitted threshold line (with
    several networks, on its own network's line, since networks differ in threshold more than
    the grid resolves), and fitted by `fit_closure_times` with those fixed thresholds. The
    outcome thresholds are censored by $t_\mathrm{max}$: a run just above the true threshold
    closes too slowly and counts as partial, so the bracket lies where
    $t_\mathrm{closure} \approx t_\mathrm{max}$, above where $t$ diverges, and the runs closest
    to it flatten the power law. `threshold_offset=True` fits a common shift $c$ of the lines
    along with $C, D$ ($\lambda_\mathrm{clo} = $ line $+ c$, by the free-threshold fit in
    $\lambda_W - $ line) to undo that. The perimeter traces are drawn at
    the $\lambda_W$ whose runs are most evenly split between closing and not (so that both
    fates show), for at most `max_traces` $p_0$ spread evenly over the sweep.

    When the table holds several groups (e.g. $N_W = 1$ and 10, or T1 on and off) or network
    families, each gets its own four files, named with a suffix such as
    `_gamma1.429_wound_cells10_t1True_hex`. A figure the data cannot support (no traces, fewer
    than two $p_0$ with a bracketed threshold, fewer than three closed runs above the threshold,
    or any error while drawing it) is skipped, with a one-line reason in the result: this
    function does not raise for the data's sake. Thresholds that are the same at every $p_0$
    (the slope is zero: e.g. every bracket the same pair of $\lambda_W$) give a flat line,
    whose $B$ is undefined: the regime diagram is drawn without a line, the threshold figure
    with the flat one, the closure times against it, and `skipped["threshold_line..."]` says
    so.

    **Arguments:**

    - `table`: a sweep table, or a `SweepResult`-like object with `.table` (and `.t`,
        `.perimeter`, used when `t`, `perimeter` are not given).
    - `t`, `perimeter`: the traces' time grid `(T,)` and perimeters `(N, T)`.
    - `out_dir`: the folder to write to (created if needed).
    - `dpi`: resolution of the PNGs (default 150).
    - `group_by`: the grouping columns.
    - `theory`: draw the mean-field curves.
    - `theory_kwargs`: extra arguments of the mean field (e.g. `rho=` of irregular networks).
    - `max_traces`: the most $p_0$ values in the traces figure.
    - `threshold_offset`: fit a shift of the threshold lines in the closure-time fit.
    - `network`: how the titles name the network: one string (e.g. "hexagonal 15 x 15"), or
        a dict from network family (e.g. "voronoi") to string. By default from the tissue
        names and, for a `SweepResult`, the cell counts of its `config`:
        "hexagonal, 225 cells", or "225 cells" for a network passed to `vmjax.sweep`
        without a name (then its placeholder name `tissue-0` is left out).

    **Returns:**

    A [`vmjax.analysis.SweepFigures`][] with the `paths` written and the `skipped` reasons.

    **Raises:**

    - `vmjax.InputError`: only for a table that is not a table at all (empty, malformed, lacking
        `p0`, `lambda_w`, `outcome` or `tissue`).
    """
    tab = as_table(table, required=("p0", "lambda_w", "outcome", "tissue"))
    if t is None:
        t = getattr(table, "t", None)
    if perimeter is None:
        perimeter = getattr(table, "perimeter", None)
    present = [g for g in group_by if g in tab]
    keys = group_keys(tab, present)
    fams = [family(str(x)) for x in tab["tissue"]]
    panels: dict[tuple, list[int]] = {}
    for i, (k, f) in enumerate(zip(keys, fams, strict=True)):
        panels.setdefault((*k, f), []).append(i)
    names = network_descriptions(table, tab)
    if isinstance(network, str):
        names = dict.fromkeys(names, network)
    elif network is not None:
        names.update({str(k): str(v) for k, v in dict(network).items()})
    out = _FigureSet(Path(out_dir), dpi, present, theory, theory_kwargs)
    for key, idx in sorted(panels.items(), key=lambda kv: str(kv[0])):
        idx = np.asarray(idx)
        sub = {k: v[idx] for k, v in tab.items()}
        info = dict(zip([*present, "family"], key, strict=True))
        sfx = _suffix(info) if len(panels) > 1 else ""
        out.network = names.get(str(info["family"]))
        th, line = out.line(sfx, sub)
        out.attempt(
            f"regime_diagram{sfx}",
            lambda sub=sub, line=line: plot_sweep_diagram(
                sub,
                # A flat line's B is undefined: the diagram shows no line (the note says why).
                fit=line if line is not None and np.isfinite(line.B) else False,
                group_by=present,
                theory=theory,
                theory_kwargs=theory_kwargs,
                network=out.network,
            ),
        )
        out.traces(sfx, sub, idx, t, perimeter, n_rows(tab), max_traces)
        out.fits(sfx, sub, idx, th, line, threshold_offset)
    return SweepFigures(paths=out.paths, skipped=out.skipped)


class _FigureSet:
    """The figures of `sweep_figures` as they are written, and the reasons for those skipped."""

    def __init__(self, out_dir: Path, dpi, present, theory, theory_kwargs):
        out_dir.mkdir(parents=True, exist_ok=True)
        self.out_dir, self.dpi, self.present = out_dir, dpi, present
        self.theory, self.theory_kwargs = theory, theory_kwargs
        self.paths: dict[str, Path] = {}
        self.skipped: dict[str, str] = {}
        self.network: str | None = None  # the title's name of the group being drawn

    def attempt(self, name: str, draw: Callable[[], "Axes"]) -> None:
        """Draw and write one figure; any error skips it (never the whole set)."""
        try:
            ax = draw()
            path = self.out_dir / f"{name}.png"
            ax.figure.savefig(path, dpi=self.dpi, pil_kwargs=PNG_OPTIONS)
            self.paths[name] = path
        except Exception as e:  # noqa: BLE001
            self.skipped[name] = f"{type(e).__name__}: {e}".replace("\n", " ")

    def traces(self, sfx, sub, idx, t, perimeter, n_all: int, max_traces: int) -> None:
        """Fig. 5 at the lambda_W whose runs are most evenly split between closing and not."""
        name = f"perimeter_traces{sfx}"
        if t is None or perimeter is None:
            self.skipped[name] = "no perimeter traces given (`t` and `perimeter`)"
            return

        def draw():
            perim = np.asarray(perimeter, dtype=np.float64)
            if perim.ndim != 2 or perim.shape[0] != n_all:
                raise ArgumentError(
                    "perimeter",
                    ArgumentError.NO_VALUE,
                    f"must have shape ({n_all}, T), got {perim.shape}",
                )
            ok = ~failed_mask(sub)
            lam = float_column(sub, "lambda_w")[ok]
            closed = outcome_column(sub)[ok] == "closed"
            values = np.unique(np.round(float_column(sub, "p0")[ok], DECIMALS))
            if values.size > max_traces:
                pick = np.unique(np.linspace(0, values.size - 1, max_traces).round())
                values = values[pick.astype(int)]
            return plot_perimeter_traces(
                t,
                perim[idx],
                sub,
                lambda_w=_pick_lambda(lam, closed),
                p0=values,
                group_by=self.present,
                network=self.network,
            )

        self.attempt(name, draw)

    def line(self, sfx, sub) -> tuple[dict | None, ThresholdFit | None]:
        """The group's thresholds and threshold line (flat where the thresholds do not depend
        on p0, with the reason in `skipped`), or `None` (the reason in `skipped` for Figs. 6a
        and 6b)."""
        try:
            th = closure_thresholds(sub, group_by=self.present)
            tp, tl, ts = threshold_points(th)
        except ValueError as e:
            reason = f"{type(e).__name__}: {e}"
            self.skipped[f"threshold_fit{sfx}"] = self.skipped[f"closure_times{sfx}"] = reason
            return None, None
        if np.unique(np.round(tp, DECIMALS)).size < 2:
            reason = (
                f"fewer than 2 p0 values with a bracketed threshold ({np.unique(tp).size}): "
                "no threshold line to fit"
            )
            self.skipped[f"threshold_fit{sfx}"] = self.skipped[f"closure_times{sfx}"] = reason
            return th, None
        try:
            line = fit_threshold_line(tp, tl, ts, allow_flat=True)
        except ValueError as e:
            reason = f"{type(e).__name__}: {e}"
            self.skipped[f"threshold_fit{sfx}"] = self.skipped[f"closure_times{sfx}"] = reason
            return th, None
        if not np.isfinite(line.B):
            self.skipped[f"threshold_line{sfx}"] = (
                f"the closure threshold is the same at every p0 swept (lambda_clo = "
                f"{line.intercept:.3g} at the {np.unique(np.round(tp, DECIMALS)).size} p0 from "
                f"{np.min(tp):g} to {np.max(tp):g}): it does not depend on p0 over this range, "
                "so the line lambda_clo = A (B - p0) is flat (A = 0) and its B, where it "
                "crosses zero, is undefined; threshold_fit shows the flat line, regime_diagram "
                "none; a finer lambda_W grid or a wider p0 range would resolve a slope"
            )
        return th, line

    def fits(self, sfx, sub, idx, th, line: ThresholdFit | None, threshold_offset: bool) -> None:
        """Fig. 6a (the threshold line) and 6b (closure times against the excess tension)."""
        if line is None:  # `line` said why
            return
        theory, theory_kwargs, present = self.theory, self.theory_kwargs, self.present

        def draw_line():
            ax = plot_threshold_fit(
                th, line, theory=theory, theory_kwargs=theory_kwargs, network=self.network
            )
            if not np.isfinite(line.B):
                _label_flat(ax, line, float(np.mean(threshold_points(th)[0])))
            return ax

        self.attempt(f"threshold_fit{sfx}", draw_line)
        name = f"closure_times{sfx}"
        t_close = np.asarray(sub.get("closure_time", np.full(idx.size, np.nan)), dtype=float)
        use = (outcome_column(sub) == "closed") & ~failed_mask(sub) & np.isfinite(t_close)
        use &= t_close > 0
        base = _run_thresholds(sub, th, line)
        if not threshold_offset:
            use &= float_column(sub, "lambda_w") > base
        if np.sum(use) < (4 if threshold_offset else 3):
            self.skipped[name] = f"too few closed runs above the threshold line ({np.sum(use)})"
            return

        def draw():
            excess = float_column(sub, "lambda_w") - base
            if threshold_offset:
                fit = fit_closure_times(excess[use], t_close[use], lambda_clo=None)
                lc = base + fit.lambda_clo
            else:
                fit = fit_closure_times(excess[use], t_close[use], lambda_clo=0.0)
                lc = base
            return plot_closure_times(
                sub,
                fit,
                lambda_clo=lc,
                theory=theory,
                theory_kwargs=theory_kwargs,
                group_by=present,
                network=self.network,
            )

        self.attempt(name, draw)


def _label_flat(ax, line: ThresholdFit, p0: float) -> None:
    """Relabel the fitted line of a flat fit (`B` undefined) in the legend of Fig. 6a, with
    its standard error at `p0` (the middle of the points)."""
    for artist in ax.get_lines():
        if str(artist.get_label()).startswith("fit"):
            artist.set_label(
                rf"fit: flat, $\lambda_\mathrm{{clo}} = {line.intercept:.3f} \pm "
                rf"{float(line.stderr(p0)):.3f}$"
                "\n"
                r"at every $p_0$ ($A = 0$, $B$ undefined)"
            )
    ax.legend(loc="upper right")


def prepare_sweep_figures() -> None:
    """Do the one-time work of a process's first `sweep_figures`, so that the call itself is
    quick: import matplotlib, load its fonts and build its mathtext parser, and compile the
    mean-field functions the figures evaluate, by drawing the four figures of a small made-up
    sweep into a temporary folder. `vmjax sweep` runs this in a background thread while the
    sweep compiles and runs. Never raises (it only warms caches).
    """
    import tempfile

    from .. import theory as mf

    try:
        p0 = np.repeat([3.0, 3.3, 3.6], 16)
        lam = np.tile(np.linspace(0.0, 1.5, 16), 3)
        gamma = DOMAINS["gamma"].default
        excess = lam - np.asarray(mf.lambda_clo(p0, gamma=gamma), dtype=float)
        closed = excess > 0.05
        n = p0.size
        table = dict(
            run=np.arange(n),
            gamma=np.full(n, gamma),
            p0=p0,
            lambda_w=lam,
            tissue=np.array(["hex"] * n),
            seed=np.full(n, -1),
            wound_cells=np.ones(n, dtype=int),
            t1=np.ones(n, dtype=bool),
            outcome=np.where(closed, "closed", np.where(excess < -0.3, "open", "partial")),
            closure_time=np.where(closed, 2.0 / np.maximum(excess, 1e-3) ** 0.8, np.nan),
            status=np.array(["ok"] * n),
        )
        t = np.linspace(0.0, 10.0, 101)
        perimeter = np.exp(-np.outer(np.maximum(excess, 0.01), t))
        with tempfile.TemporaryDirectory() as out:
            sweep_figures(table, t, perimeter, out)
    except Exception:  # noqa: BLE001  (a warm-up: the real call reports its own errors)
        pass
