"""What the sweep figures share: outcome markers, colours, symbols, and the panel of a table."""

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .._domains import ArgumentError
from ._thresholds import family, group_keys

#: Marker and colour of each outcome: distinct in shape as well as colour, so that they survive
#: greyscale printing (open is hollow, closed filled).
OUTCOME_STYLES: dict[str, dict[str, Any]] = {
    "closed": dict(marker="o", color="#2166ac", filled=True),
    "partial": dict(marker="^", color="#e08214", filled=True),
    "open": dict(marker="s", color="#b2182b", filled=False),
    "failed": dict(marker="x", color="0.55", filled=True),
}

FIT_COLOUR = "k"
THEORY_COLOUR = "#1b7837"
BAND_COLOUR = "0.6"


SYMBOL = {
    "p0": r"$p_0$",
    "lambda_w": r"$\lambda_W$",
    "gamma": r"$\gamma$",
    "wound_cells": r"$N_W$",
}


def panel(tab: Mapping[str, np.ndarray], group_by: Sequence[str]) -> dict[str, Any]:
    """The single group (and network family) of a table's rows, or an `ArgumentError` (`table`)
    naming them."""
    present = [g for g in group_by if g in tab]
    keys = group_keys(tab, present)
    fams = [family(str(t)) for t in tab["tissue"]] if "tissue" in tab else ["" for _ in keys]
    panels = sorted({(*k, f) for k, f in zip(keys, fams, strict=True)}, key=str)
    if len(panels) > 1:
        names = [*present, "family"]
        shown = [dict(zip(names, p, strict=True)) for p in panels[:6]]
        hint = ", ".join(f"{n}=..." for n in present[:2]) or "tissue=..."
        raise ArgumentError(
            "table",
            ArgumentError.NO_VALUE,
            f"holds {len(panels)} groups ({shown}{' ...' if len(panels) > 6 else ''}); "
            f"one figure shows one: select it with `vmjax.analysis.select(table, {hint})`",
        )
    info = dict(zip(present, panels[0][:-1], strict=True))
    info["family"] = panels[0][-1]
    return info


#: How titles name the network families of `vmjax sweep --network`; "tissue" is the family of
#: the placeholder names `tissue-0, tissue-1, ...` that `vmjax.sweep` gives unnamed networks,
#: which says nothing and is left out.
FAMILY_NAMES = {"hex": "hexagonal", "voronoi": "Voronoi", "tissue": ""}


def describe(info: Mapping[str, Any], network: str | None = None) -> str:
    """A title for one panel: the network (`network`, else its family's name), then N_W, gamma
    and T1, and any other grouping column."""
    parts = []
    family_name = str(info.get("family") or "")
    name = network if network is not None else FAMILY_NAMES.get(family_name, family_name)
    if name:
        parts.append(str(name))
    if "wound_cells" in info:
        parts.append(rf"$N_W = {info['wound_cells']:g}$")
    if "gamma" in info:
        parts.append(rf"$\gamma = {info['gamma']:g}$")
    if "t1" in info:
        parts.append("T1 on" if bool(info["t1"]) else "T1 off")
    for k, v in info.items():
        if k not in ("family", "wound_cells", "gamma", "t1"):
            parts.append(f"{k} = {v}")
    return ", ".join(parts)


def theory_params(info: Mapping[str, Any], theory_kwargs: Mapping[str, Any] | None) -> dict:
    params: dict[str, Any] = {}
    if "gamma" in info:
        params["gamma"] = float(info["gamma"])
    if "wound_cells" in info:
        params["n_wound"] = float(info["wound_cells"])
    params.update(theory_kwargs or {})
    return params


def outcome_handle(name: str, *, size: float = 6.0, colour: str | None = None):
    from matplotlib.lines import Line2D

    style = OUTCOME_STYLES[name]
    c = colour or style["color"]
    return Line2D(
        [],
        [],
        ls="none",
        marker=style["marker"],
        ms=size,
        mec="0.15" if colour else c,
        mfc=(c if style["filled"] else "none") if name != "failed" else c,
        mew=1.0,
        color=c,
        label=name,
    )


def draw_band(ax, grid, lo, hi, n_sigma: float | None) -> None:
    """The grey band of a fit's uncertainty, labelled "+-n sigma band" unless `n_sigma` is
    `None`."""
    label = None if n_sigma is None else rf"$\pm{n_sigma:g}\sigma$ band"
    ax.fill_between(grid, lo, hi, color=BAND_COLOUR, alpha=0.35, lw=0, zorder=1, label=label)
