"""Tests of the mean field's figures (vmjax/analysis/_theory_figures.py): Figs. 2 and 3, drawn
from `vmjax.theory`'s numbers, and the renamed sweep diagram."""

import numpy as np
import pytest

import vmjax.analysis as va
import vmjax.theory as T
from vmjax._domains import ArgumentError


def test_figures():
    fig = va.meanfield_energy_figure()
    assert len(fig.axes) == 2
    fig = va.meanfield_regimes_figure((1, 10), resolution=121)
    assert len(fig.axes) == 2
    assert [len(ax.child_axes) for ax in fig.axes] == [1, 0]  # a zoom on the N_W = 1 sliver
    # Rendering to a file is tested through the CLI (tests/cli/test_cli_theory.py).
    with pytest.raises(ArgumentError, match="p0_range"):
        va.plot_meanfield_regimes(p0_range=(4.0, 3.0))
    with pytest.raises(ArgumentError, match="resolution"):
        T.regime_diagram_data(resolution=1)
    with pytest.raises(ArgumentError, match="n_wound"):
        va.meanfield_regimes_figure(())
    with pytest.raises(ArgumentError, match="gamma"):
        va.plot_meanfield_regimes(gamma=-1.0, resolution=11)


def test_energy_plot_shows_positive_perimeters_with_units():
    """The energy landscape runs over p_W >= 0 (also when asked for (-2, 2), as the CLI does),
    its axes say their units, and `negative=True` draws the formal continuation, shaded."""
    figures = (
        va.meanfield_energy_figure(resolution=101),
        va.meanfield_energy_figure(x_range=(-2, 2), resolution=101),
    )
    for fig in figures:
        for ax in fig.axes[:2]:
            assert ax.get_xlim() == pytest.approx((0.0, 2.0))
            for line in ax.get_lines():
                x = np.asarray(line.get_xdata(), dtype=float)
                assert x.size == 0 or np.all(x >= 0.0)
    ax = va.plot_meanfield_energy(resolution=101)
    assert ax.get_xlabel() == r"wound perimeter $p_W\ /\ p_W(0)$"
    assert "units of $K A_0^2$" in ax.get_ylabel()
    assert "N_W = 10" in ax.get_title()  # its own default N_W
    (top,) = ax.child_axes  # the same axis in units of sqrt(A0)
    assert "sqrt{A_0}" in top.get_xlabel()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "minimum" in labels and any(lab.startswith("initial wound") for lab in labels)
    ax = va.plot_meanfield_energy(x_range=(-2.0, 2.0), negative=True, resolution=101)
    assert ax.get_xlim() == pytest.approx((-2.0, 2.0))
    assert any("formal continuation" in t.get_text() for t in ax.get_legend().get_texts())
    with pytest.raises(ArgumentError, match="below p_W = 0"):
        va.plot_meanfield_energy(x_range=(-2.0, -1.0))


def test_regime_diagram_explains_regimes_and_markers():
    """The legend says what each regime means and what the dot, cross and star are."""
    fig = va.meanfield_regimes_figure((1, 10), resolution=41)
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    for name, words in zip(
        T.REGIME_NAMES, ("wound opens", "partial closure", "closes", "closes"), strict=True
    ):
        (caption,) = [lab for lab in labels if lab.startswith(f"{name}: ")]
        assert words in caption
    assert any(lab.startswith(r"$p_0^*$") for lab in labels)  # the star
    assert any("first order (Eq. 9)" in lab for lab in labels)  # the cross
    assert any("double well ends" in lab for lab in labels)  # the dot
    markers = {h.get_marker() for h in legend.legend_handles if hasattr(h, "get_marker")}
    assert {"o", "x", "*"} <= markers
    ax = va.plot_meanfield_regimes(resolution=41, inset=False)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert sum(t.startswith(("I: ", "II: ", "IIIa: ", "IIIb: ")) for t in texts) == 4
    assert ax.get_title() == r"$N_W = 1$, $N_C = 225$, $\gamma = 1.429$"


def test_old_names_warn_and_draw_the_same():
    with pytest.warns(DeprecationWarning, match="plot_meanfield_regimes"):
        old = T.plot_regime_diagram
    ax = old(resolution=21, inset=False, legend=False, n_wound=10)
    assert ax.get_title().startswith("$N_W = 10$")
    table = {  # one grid point closed, one open, as a sweep's table
        "gamma": np.array([1.429, 1.429]),
        "p0": np.array([3.5, 3.5]),
        "lambda_w": np.array([0.5, 1.5]),
        "tissue": np.array(["hex", "hex"]),
        "seed": np.array([0, 0]),
        "wound_cells": np.array([1, 1]),
        "t1": np.array([True, True]),
        "outcome": np.array(["open", "closed"]),
        "closure_time": np.array([np.nan, 3.0]),
        "n_t1": np.array([0, 0]),
        "status": np.array(["ok", "ok"]),
    }
    with pytest.warns(DeprecationWarning, match="plot_sweep_diagram"):
        ax = va.plot_regime_diagram(table, fit=False, theory=False, legend=False)
    new = va.plot_sweep_diagram(table, fit=False, theory=False, legend=False)
    assert ax.get_title() == new.get_title() and len(ax.collections) == len(new.collections)
