"""Tests of vmjax.analysis: threshold extraction, the two fits and the sweep figures.

Synthetic sweep tables whose truth is known (outcomes from a threshold line, closure times from
a power law, perimeters decaying or growing) stand in for the sweep engine.
"""

import numpy as np
import pytest

import vmjax.analysis as va
from vmjax import theory

A0, B0 = 1.2, 3.9
P0_GRID = np.round(np.arange(2.90, 3.80 + 1e-9, 0.03), 10)
LAM_GRID = np.round(np.arange(0.0, 1.5 + 1e-9, 0.1), 10)


def synthetic_sweep(
    *,
    a=A0,
    b=B0,
    n_tissues=1,
    spread=0.0,
    c=2.0,
    d=1.0,
    t_max=10.0,
    wound_cells=1,
    t1=True,
    gamma=1.429,
    fail_fraction=0.0,
    n_t=101,
    seed=0,
):
    """A sweep table plus traces: closed iff lambda_W > a (b - p0) (+ a shift per network).

    Closed runs have t = c (lambda_W - lambda_clo)^-d; those slower than t_max are partial, as
    are the runs just below the threshold; the rest open.
    """
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, t_max, n_t)
    cols = {k: [] for k in ("gamma", "p0", "lambda_w", "tissue", "seed", "wound_cells", "t1")}
    cols.update({k: [] for k in ("outcome", "closure_time", "n_t1", "status")})
    perims = []
    shifts = rng.normal(0.0, spread, n_tissues) if n_tissues > 1 else np.zeros(1)
    for k in range(n_tissues):
        name = "hex" if n_tissues == 1 else f"voronoi-{k}"
        for p0 in P0_GRID:
            lam_c = a * (b - p0) + shifts[k]
            for lam in LAM_GRID:
                excess = lam - lam_c
                p_init = np.sqrt(1.0 * wound_cells / 0.0481)
                if excess > 0 and c * excess**-d < t_max:
                    outcome, tc = "closed", c * excess**-d
                    y = p_init * (1.0 - 0.875 * t / tc)
                    y[t > tc] = np.nan
                elif excess > -0.05:
                    outcome, tc = "partial", np.nan
                    y = p_init * (1.0 - 0.3 * (1.0 - np.exp(-t / 3.0)) * np.sign(excess + 1e-12))
                else:
                    outcome, tc = "open", np.nan
                    y = p_init * (1.0 + 0.2 * (-excess) * t)
                    y[y > np.sqrt(2.0) * p_init] = np.nan
                status = "ok"
                if rng.random() < fail_fraction:
                    outcome, tc, status = "failed", np.nan, "RuntimeError: solver failed"
                    y = np.full_like(t, np.nan)
                for key, val in (
                    ("gamma", gamma),
                    ("p0", p0),
                    ("lambda_w", lam),
                    ("tissue", name),
                    ("seed", -1 if n_tissues == 1 else k),
                    ("wound_cells", wound_cells),
                    ("t1", t1),
                    ("outcome", outcome),
                    ("closure_time", tc),
                    ("n_t1", 0),
                    ("status", status),
                ):
                    cols[key].append(val)
                perims.append(y)
    table = {k: np.asarray(v) for k, v in cols.items()}
    perim = np.asarray(perims)
    table["perimeter_0"] = perim[:, 0]
    table["perimeter_final"] = np.array(
        [y[np.isfinite(y)][-1] if np.any(np.isfinite(y)) else np.nan for y in perim]
    )
    table["area_0"] = np.full(len(perim), 1.0 * wound_cells)
    table["area_final"] = table["area_0"] * (table["perimeter_final"] / table["perimeter_0"]) ** 2
    return table, t, perim


def small_table(lams, outcomes, p0=3.5, tissue="hex", status=None):
    n = len(lams)
    return {
        "gamma": np.full(n, 1.429),
        "p0": np.full(n, p0),
        "lambda_w": np.asarray(lams, dtype=float),
        "tissue": np.full(n, tissue),
        "seed": np.full(n, -1),
        "wound_cells": np.full(n, 1),
        "t1": np.full(n, True),
        "outcome": np.asarray(outcomes),
        "status": np.asarray(status if status is not None else ["ok"] * n),
    }


# ----------------------------------------------------------------------------------------------
# Thresholds.
# ----------------------------------------------------------------------------------------------


def test_thresholds_bracket_the_true_line_and_fit_recovers_it():
    table, _, _ = synthetic_sweep(c=0.01)  # closed iff lambda_W > the line, on this grid
    th = va.closure_thresholds(table)
    assert len(th["p0"]) == P0_GRID.size
    assert set(th["kind"]) == {"bracketed"}
    true = A0 * (B0 - th["p0"])
    assert np.all(th["lambda_lo"] <= true + 1e-9) and np.all(true < th["lambda_hi"] + 1e-9)
    np.testing.assert_allclose(th["lambda_hi"] - th["lambda_lo"], 0.1, atol=1e-9)
    np.testing.assert_allclose(th["sigma"], 0.05, atol=1e-9)
    assert np.all(th["n_runs"] == LAM_GRID.size) and np.all(th["n_failed"] == 0)
    assert np.all(th["gamma"] == 1.429) and np.all(th["t1"]) and np.all(th["wound_cells"] == 1)
    fit = va.fit_threshold_line(th["p0"], th["lambda_clo"], th["sigma"])
    assert abs(fit.A - A0) < 3 * fit.A_stderr and abs(fit.B - B0) < 3 * fit.B_stderr
    # Within the grid resolution: the line is off by less than a bracket half-width.
    assert np.max(np.abs(fit(P0_GRID) - A0 * (B0 - P0_GRID))) < 0.05
    assert fit.dof == P0_GRID.size - 2 and fit.n_points == P0_GRID.size


def test_threshold_partial_counts_as_not_closed():
    table, _, _ = synthetic_sweep(c=2.0)  # slow closures near the threshold are "partial"
    th = va.closure_thresholds(table)
    true = A0 * (B0 - th["p0"])
    ok = th["kind"] == "bracketed"
    # The bracket sits where t = c / excess falls below t_max, i.e. 0.2 above the true line.
    assert np.all(th["lambda_lo"][ok] <= true[ok] + 0.2 + 1e-9)
    assert np.all(th["lambda_hi"][ok] > true[ok] + 0.2 - 1e-9)


def test_degenerate_curves_are_flagged():
    lams = [0.0, 0.1, 0.2, 0.3]
    th = va.closure_thresholds(small_table(lams, ["open", "partial", "open", "partial"]))
    assert th["kind"][0] == "above" and np.isnan(th["lambda_clo"][0])
    assert th["lambda_lo"][0] == 0.3 and np.isnan(th["lambda_hi"][0]) and np.isnan(th["sigma"][0])
    th = va.closure_thresholds(small_table(lams, ["closed"] * 4))
    assert th["kind"][0] == "below" and np.isnan(th["lambda_clo"][0])
    assert th["lambda_hi"][0] == 0.0 and np.isnan(th["lambda_lo"][0])
    th = va.closure_thresholds(small_table(lams, ["failed"] * 4))
    assert th["kind"][0] == "none" and th["n_failed"][0] == 4 and th["n_runs"][0] == 0


def test_non_monotone_and_failed_rows():
    lams = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    outcomes = ["open", "closed", "open", "partial", "failed", "closed", "closed"]
    th = va.closure_thresholds(small_table(lams, outcomes))
    # The failed run at 0.4 is excluded; the closure at 0.1 below a failure does not count.
    assert th["kind"][0] == "bracketed"
    assert (th["lambda_lo"][0], th["lambda_hi"][0]) == (0.3, 0.5)
    np.testing.assert_allclose([th["lambda_clo"][0], th["sigma"][0]], [0.4, 0.1])
    assert th["n_nonmonotone"][0] == 1 and th["n_failed"][0] == 1 and th["n_runs"][0] == 6
    # A status other than "ok" also marks a run failed, whatever its outcome says.
    status = ["ok"] * 6 + ["ValueError: bad mesh"]
    th = va.closure_thresholds(small_table(lams, ["open"] * 3 + ["closed"] * 4, status=status))
    assert (th["lambda_lo"][0], th["lambda_hi"][0], th["n_failed"][0]) == (0.2, 0.3, 1)


def test_several_networks_mean_and_standard_error():
    table, _, _ = synthetic_sweep(n_tissues=10, spread=0.1, c=0.01, seed=3)
    th = va.closure_thresholds(table)
    mean = th["is_mean"]
    assert np.sum(mean) == P0_GRID.size and np.all(th["tissue"][mean] == "voronoi-mean")
    assert np.sum(~mean) == 10 * P0_GRID.size and set(th["family"]) == {"voronoi"}
    k = int(np.flatnonzero(mean & np.isclose(th["p0"], 3.2))[0])
    block = ~mean & np.isclose(th["p0"], 3.2)
    assert list(th["tissue"][block]) == [f"voronoi-{i}" for i in range(10)]
    if np.all(th["kind"][block] == "bracketed"):
        est = th["lambda_clo"][block]
        sem = est.std(ddof=1) / np.sqrt(10)
        np.testing.assert_allclose(th["lambda_clo"][k], est.mean())
        np.testing.assert_allclose(th["sem"][k], sem)
        np.testing.assert_allclose(th["sigma"][k], np.hypot(sem, 0.05))
        assert th["kind"][k] == "bracketed" and th["n_tissues"][k] == 10
    # The fit uses the mean rows and finds the line within its errors.
    before = {k: v.copy() for k, v in th.items()}
    p, lam, sig = va.threshold_points(th)
    for key in th:  # the table is not modified
        np.testing.assert_array_equal(th[key], before[key])
    assert p.size == np.sum(mean & (th["kind"] == "bracketed"))
    fit = va.fit_threshold_line(p, lam, sig)
    assert abs(fit.A - A0) < 3 * fit.A_stderr + 0.05 and abs(fit.B - B0) < 3 * fit.B_stderr + 0.03
    # Pooled: one curve per p0; a lambda_W closes only if every network closes there.
    pooled = va.closure_thresholds(table, per_tissue=False)
    assert len(pooled["p0"]) == P0_GRID.size and set(pooled["tissue"]) == {"all"}
    j = int(np.flatnonzero(np.isclose(pooled["p0"], 3.2))[0])
    assert pooled["lambda_hi"][j] == np.max(th["lambda_hi"][block])


def test_mixed_kinds_across_networks():
    lams = [0.0, 0.1, 0.2]
    t_a = small_table(lams, ["open", "closed", "closed"], tissue="voronoi-0")
    t_b = small_table(lams, ["open", "open", "open"], tissue="voronoi-1")
    table = {k: np.concatenate([t_a[k], t_b[k]]) for k in t_a}
    th = va.closure_thresholds(table)
    k = int(np.flatnonzero(th["is_mean"])[0])
    assert th["kind"][k] == "mixed" and th["lambda_clo"][k] == pytest.approx(0.05)
    assert np.isnan(th["sem"][k])


def test_accepts_a_sweep_result_and_select():
    table, t, perim = synthetic_sweep(c=0.1)

    class Result:
        pass

    res = Result()
    res.table, res.t, res.perimeter, res.area = table, t, perim, perim
    a, b = va.closure_thresholds(res), va.closure_thresholds(table)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    sub = va.select(res, p0=3.53, lambda_w=[0.1, 0.2])
    assert len(sub["p0"]) == 2 and np.allclose(sub["p0"], 3.53)


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda t: {}, "empty"),
        (lambda t: {k: v[:0] for k, v in t.items()}, "empty"),
        (lambda t: t | {"p0": t["p0"][:-1]}, "equal lengths"),
        (lambda t: t | {"p0": np.where(np.arange(len(t["p0"])) == 2, np.nan, t["p0"])}, "NaN"),
        (lambda t: t | {"outcome": np.full(len(t["p0"]), "exploded")}, "unknown values"),
        (lambda t: {k: v for k, v in t.items() if k != "lambda_w"}, "lacks the column"),
        (lambda t: [1, 2, 3], "dict of equal-length"),
    ],
)
def test_thresholds_bad_tables(mutate, match):
    table = small_table([0.0, 0.1, 0.2], ["open", "closed", "closed"])
    with pytest.raises(ValueError, match=match):
        va.closure_thresholds(mutate(table))
    with pytest.raises(ValueError, match="group_by"):
        va.closure_thresholds(table, group_by=("nope",))


def test_theory_threshold_is_eq10():
    p0 = np.array([3.0, 3.5, 3.7])
    p0_crit = float(theory.p0_crit())
    np.testing.assert_allclose(va.theory_threshold(p0), 1.429 * (p0_crit - p0), rtol=1e-12)
    np.testing.assert_allclose(
        va.theory_threshold(p0, 2.0, 10), 2.0 * np.sqrt(10) * (p0_crit - p0), rtol=1e-12
    )
    with pytest.raises(ValueError, match="gamma"):
        va.theory_threshold(p0, gamma=-1.0)


# ----------------------------------------------------------------------------------------------
# The threshold line.
# ----------------------------------------------------------------------------------------------


def test_threshold_line_exact_data():
    p0 = np.linspace(3.0, 3.7, 8)
    fit = va.fit_threshold_line(p0, 1.3 * (3.8 - p0), np.full(8, 0.02))
    np.testing.assert_allclose([fit.A, fit.B], [1.3, 3.8], rtol=1e-12)
    assert fit.chi2 < 1e-20 and fit.absolute_sigma
    lo, hi = fit.band(p0)
    np.testing.assert_allclose(0.5 * (lo + hi), fit(p0))
    assert np.all(hi - lo > 0)
    # Two points with sigma are enough (dof = 0).
    two = va.fit_threshold_line([3.0, 3.5], [1.0, 0.5], [0.1, 0.1])
    np.testing.assert_allclose([two.A, two.B], [1.0, 4.0])
    assert two.dof == 0 and np.isfinite(two.A_stderr)


def test_threshold_line_noise_within_errors_and_monte_carlo():
    rng = np.random.default_rng(1)
    p0 = np.linspace(2.9, 3.7, 20)
    sigma = np.full(20, 0.03)
    true = 1.3 * (3.8 - p0)
    fits = [
        va.fit_threshold_line(p0, true + sigma * rng.normal(size=20), sigma) for _ in range(400)
    ]
    a, b = np.array([f.A for f in fits]), np.array([f.B for f in fits])
    f = fits[0]
    assert abs(f.A - 1.3) < 3 * f.A_stderr and abs(f.B - 3.8) < 3 * f.B_stderr
    # The delta-method errors agree with the Monte Carlo spread (to its sampling error, ~4%).
    assert a.std() == pytest.approx(f.A_stderr, rel=0.15)
    assert b.std() == pytest.approx(f.B_stderr, rel=0.15)
    np.testing.assert_allclose(
        np.corrcoef(a, b)[0, 1], f.cov[0, 1] / (f.A_stderr * f.B_stderr), atol=0.1
    )
    # The band of the line covers the truth about 95% of the time at a given p0.
    covered = [
        np.all(
            (lambda lh: (lh[0] <= 1.3 * (3.8 - 3.3)) & (1.3 * (3.8 - 3.3) <= lh[1]))(g.band(3.3))
        )
        for g in fits
    ]
    assert 0.9 < np.mean(covered) < 0.99
    # Unweighted: the covariance is scaled by the scatter, so it matches too.
    uw = [va.fit_threshold_line(p0, true + 0.03 * rng.normal(size=20)) for _ in range(300)]
    assert np.std([g.A for g in uw]) == pytest.approx(np.median([g.A_stderr for g in uw]), rel=0.2)
    assert not uw[0].absolute_sigma


@pytest.mark.parametrize(
    "args, match",
    [
        (([3.0], [0.5], [0.1]), "at least 2 points"),
        (([], [], None), "at least 3 points"),
        (([3.0, 3.1], [0.5, 0.4]), "at least 3 points"),
        (([3.0, np.nan, 3.2], [0.5, 0.4, 0.3]), "NaN"),
        (([3.0, 3.1, 3.2], [0.5, 0.4]), "equal lengths"),
        (([3.0, 3.1], [0.5, 0.4], [0.1, 0.0]), "positive"),
        (([3.0, 3.0, 3.0], [0.5, 0.4, 0.3]), "one p0"),
        (([3.0, 3.1, 3.2], [0.5, 0.5, 0.5]), "slope"),
        (([[3.0, 3.1]], [[0.5, 0.4]]), "1-D"),
        (("abc", [0.5]), "numbers"),
    ],
)
def test_threshold_line_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        va.fit_threshold_line(*args)


# ----------------------------------------------------------------------------------------------
# Closure times.
# ----------------------------------------------------------------------------------------------

C0, D0, LC0 = 2.5, 1.1, 0.3


def noisy_times(lam, rng, noise=0.02, lc=LC0):
    return C0 * (lam - lc) ** -D0 * np.exp(noise * rng.normal(size=lam.shape))


def test_closure_times_fixed_threshold():
    rng = np.random.default_rng(2)
    lam = np.linspace(0.35, 1.5, 24)
    fit = va.fit_closure_times(lam, noisy_times(lam, rng), lambda_clo=LC0)
    assert abs(fit.C - C0) < 3 * fit.C_stderr and abs(fit.D - D0) < 3 * fit.D_stderr
    assert fit.C == pytest.approx(C0, rel=0.03) and fit.D == pytest.approx(D0, rel=0.03)
    assert fit.lambda_clo == LC0 and fit.lambda_clo_stderr == 0 and not fit.lambda_clo_free
    assert fit.dof == 22 and fit.converged
    lo, hi = fit.band(lam)
    truth = C0 * (lam - LC0) ** -D0
    assert np.all(lo < truth) and np.all(truth < hi)
    np.testing.assert_allclose(fit(lam), fit.at_excess(lam - LC0))
    assert np.isnan(fit(0.2))  # below the threshold


def test_closure_times_free_threshold():
    rng = np.random.default_rng(4)
    lam = np.linspace(0.32, 1.5, 30)
    fit = va.fit_closure_times(lam, noisy_times(lam, rng, noise=0.01))
    assert fit.lambda_clo_free and fit.converged and fit.dof == 27
    for value, err, true in [
        (fit.C, fit.C_stderr, C0),
        (fit.D, fit.D_stderr, D0),
        (fit.lambda_clo, fit.lambda_clo_stderr, LC0),
    ]:
        assert abs(value - true) < 3 * err, (value, err, true)
    assert fit.lambda_clo == pytest.approx(LC0, abs=0.01)
    assert fit.cov.shape == (3, 3) and np.all(np.linalg.eigvalsh(fit.cov) > 0)
    # The band covers the truth and, relative to t, widens towards the threshold, where the
    # threshold's own uncertainty dominates.
    lo, hi = fit.band(lam)
    truth = C0 * (lam - LC0) ** -D0
    assert np.all(lo < truth) and np.all(truth < hi)
    rel = (hi - lo) / fit(lam)
    assert rel[0] > 2 * rel[-1]


def test_closure_times_pooled_thresholds():
    rng = np.random.default_rng(5)
    lc = np.repeat([0.2, 0.5, 0.8], 10)
    lam = lc + np.tile(np.linspace(0.05, 0.9, 10), 3)
    t = C0 * (lam - lc) ** -D0 * np.exp(0.02 * rng.normal(size=30))
    fit = va.fit_closure_times(lam, t, lambda_clo=lc)
    assert abs(fit.D - D0) < 3 * fit.D_stderr and np.isnan(fit.lambda_clo)
    with pytest.raises(ValueError, match="at_excess"):
        fit(1.0)
    lo, hi = fit.band_excess(np.array([0.1, 0.5]))
    assert np.all(lo < C0 * np.array([0.1, 0.5]) ** -D0) and np.all(hi > lo)


@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        (([0.5, 0.6, np.nan], [1.0, 2.0, 3.0]), {"lambda_clo": 0.1}, "NaN"),
        (([0.5, 0.6, 0.7], [1.0, 2.0]), {"lambda_clo": 0.1}, "equal lengths"),
        (([0.5, 0.6, 0.7], [1.0, 0.0, 3.0]), {"lambda_clo": 0.1}, "positive"),
        (([0.5, 0.6, 0.7], [3.0, 2.0, 1.0]), {"lambda_clo": 0.55}, "exceed lambda_clo"),
        (([0.5, 0.6], [2.0, 1.0]), {"lambda_clo": 0.1}, ">= 3 points"),
        (([0.5, 0.6, 0.7], [3.0, 2.0, 1.0]), {}, ">= 4 points"),
        (([0.5, 0.5, 0.6, 0.6], [3.0, 2.9, 2.0, 2.1]), {}, "3 distinct"),
        (([], []), {"lambda_clo": 0.1}, ">= 3 points"),
        (([0.5, 0.6, 0.7], [3.0, 2.0, 1.0]), {"lambda_clo": [0.1, 0.2]}, "equal lengths"),
    ],
)
def test_closure_times_bad_input(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        va.fit_closure_times(*args, **kwargs)


# ----------------------------------------------------------------------------------------------
# Figures.
# ----------------------------------------------------------------------------------------------


def _check_pngs(report, names):
    assert sorted(report.paths) == sorted(names), report.skipped
    for path in report.paths.values():
        assert path.suffix == ".png" and path.stat().st_size > 5_000
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


NAMES = ["regime_diagram", "perimeter_traces", "threshold_fit", "closure_times"]


def test_sweep_figures_hexagonal(tmp_path):
    table, t, perim = synthetic_sweep(fail_fraction=0.02, seed=7)
    report = va.sweep_figures(table, t, perim, tmp_path / "hex", dpi=72)
    _check_pngs(report, NAMES)
    assert report.skipped == {}


def test_sweep_figures_several_networks(tmp_path):
    table, t, perim = synthetic_sweep(n_tissues=4, spread=0.1, fail_fraction=0.02, seed=8)

    class Result:
        pass

    res = Result()
    res.table, res.t, res.perimeter = table, t, perim
    report = va.sweep_figures(res, out_dir=tmp_path, dpi=72, threshold_offset=True)
    _check_pngs(report, NAMES)
    ax = va.plot_perimeter_traces(res, lambda_w=0.7)
    assert ax.figure.axes[-1].get_ylabel() == "$p_0$"  # the colour bar


def test_sweep_figures_skip_what_the_data_cannot_support(tmp_path):
    table, t, perim = synthetic_sweep()
    one_p0 = va.select(table, p0=3.2)
    report = va.sweep_figures(one_p0, out_dir=tmp_path, dpi=72)
    assert sorted(report.paths) == ["regime_diagram"]
    assert "fewer than 2 p0" in report.skipped["threshold_fit"]
    assert "fewer than 2 p0" in report.skipped["closure_times"]
    assert "no perimeter traces" in report.skipped["perimeter_traces"]
    # Two groups: one set of files per group, named by it.
    other = synthetic_sweep(wound_cells=10, a=3.5, b=3.85)[0]
    both = {k: np.concatenate([table[k], other[k]]) for k in table}
    report = va.sweep_figures(both, out_dir=tmp_path / "groups", dpi=72, theory=False)
    assert len(report.paths) == 6 and all("wound_cells" in k for k in report.paths)
    with pytest.raises(ValueError, match="select"):
        va.plot_regime_diagram(both)


def test_plot_functions_on_given_axes(tmp_path):
    from matplotlib.figure import Figure

    table, t, perim = synthetic_sweep(n_tissues=3, spread=0.05, seed=9)
    fig = Figure(figsize=(10, 8), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    assert va.plot_regime_diagram(table, ax=axes[0], theory=False) is axes[0]
    va.plot_perimeter_traces(t, perim, table, ax=axes[1], lambda_w=0.5, p0=[3.02, 3.32, 3.62])
    th = va.closure_thresholds(table)
    fit = va.fit_threshold_line(*va.threshold_points(th))
    va.plot_threshold_fit(th, fit, ax=axes[2], theory=False)
    va.plot_closure_times(table, None, ax=axes[3], lambda_clo=fit, theory=False)
    fig.savefig(tmp_path / "all.png", dpi=60)
    assert (tmp_path / "all.png").stat().st_size > 10_000


def test_perimeter_traces_selection():
    table, t, perim = synthetic_sweep(seed=10)
    with pytest.raises(ValueError, match="several lambda_w values"):
        va.plot_perimeter_traces(t, perim, table)
    with pytest.raises(ValueError, match="not in the table"):
        va.plot_perimeter_traces(t, perim, table, lambda_w=0.55)
    with pytest.raises(ValueError, match="shape"):
        va.plot_perimeter_traces(t, perim[:, :-1], table, lambda_w=0.5)
    with pytest.raises(ValueError, match="one number"):
        va.plot_perimeter_traces(t, perim, table, lambda_w=[0.5, 0.6])
    ax = va.plot_perimeter_traces(t, perim, table, by="lambda_w", p0=3.5, normalise=False)
    assert ax.get_xlabel().startswith("time")
    # A closed run is drawn at 0 after closure; the normalised curves start at 1.
    at = np.isclose(table["p0"], 3.5)
    ax = va.plot_perimeter_traces(t, perim[at], va.select(table, p0=3.5), lambda_w=1.5)
    (line,) = [ln for ln in ax.get_lines() if len(ln.get_ydata()) == t.size]
    y = np.asarray(line.get_ydata())
    last = np.flatnonzero(np.isfinite(y))[-1]
    assert y[0] == pytest.approx(1.0) and y[last] == 0.0 and 0.0 < y[last - 1] < 0.2
