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
        (([3.0, 3.1, 3.2], [0.5, 0.5, 0.5]), "does not depend on p0"),
        (([[3.0, 3.1]], [[0.5, 0.4]]), "1-D"),
        (("abc", [0.5]), "numbers"),
    ],
)
def test_threshold_line_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        va.fit_threshold_line(*args)


def test_threshold_line_two_points_has_no_chi2_per_dof():
    """Through two points the line fits exactly: chi^2/dof is undefined (NaN, not 0), the
    figure says so, and relative errors (scaled by chi^2/dof) are refused."""
    two = va.fit_threshold_line([3.2, 3.5], [0.85, 0.45], [0.05, 0.05])
    assert two.dof == 0 and np.isnan(two.chi2_per_dof)
    three = va.fit_threshold_line([3.2, 3.35, 3.5], [0.85, 0.6, 0.45], [0.05, 0.05, 0.05])
    assert three.chi2_per_dof == pytest.approx(three.chi2 / 1) and three.chi2_per_dof > 0
    with pytest.raises(ValueError, match="at least 3 points"):
        va.fit_threshold_line([3.2, 3.5], [0.85, 0.45], [0.05, 0.05], absolute_sigma=False)
    table = synthetic_sweep()[0]
    th = va.closure_thresholds(table)
    keep = np.isin(np.round(th["p0"], 2), [3.2, 3.5])
    ax = va.plot_threshold_fit({k: v[keep] for k, v in th.items()}, theory=False)
    (label,) = [t.get_text() for t in ax.get_legend().get_texts() if "fit" in t.get_text()]
    assert "n/a (2 points, no degree of freedom)" in label and "0.00" not in label
    ax = va.plot_threshold_fit(th, theory=False)
    (label,) = [t.get_text() for t in ax.get_legend().get_texts() if "fit" in t.get_text()]
    assert r"$\chi^2/\mathrm{dof} = " in label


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
        va.plot_sweep_diagram(both)


def test_sweep_figure_titles_name_the_network(tmp_path, monkeypatch):
    """A sweep of a network passed without a name (`tissue-0`) is titled by its size, not by
    the placeholder; "hex" reads "hexagonal"; `network=` overrides."""
    from vmjax.analysis import _sweep_figures as sf

    table, t, perim = synthetic_sweep(seed=3)

    class Result:
        pass

    res = Result()
    res.table = dict(table, tissue=np.array(["tissue-0"] * len(table["p0"])))
    res.t, res.perimeter = t, perim
    res.config = dict(tissues=[dict(name="tissue-0", seed=-1, n_cells=224, wound_cells=1)])
    titles = {}
    attempt = sf._FigureSet.attempt

    def record(self, name, draw):
        def drawn():
            ax = draw()
            titles[name] = ax.get_title()
            return ax

        attempt(self, name, drawn)

    monkeypatch.setattr(sf._FigureSet, "attempt", record)
    report = va.sweep_figures(res, out_dir=tmp_path / "py", dpi=40, theory=False)
    _check_pngs(report, NAMES)
    assert sorted(titles) == sorted(NAMES)
    for title in titles.values():
        assert title.startswith("225 cells, $N_W = 1$") and "tissue" not in title
    va.sweep_figures(table, t, perim, out_dir=tmp_path / "hex", dpi=40, theory=False)
    assert all(title.startswith("hexagonal, $N_W = 1$") for title in titles.values())
    va.sweep_figures(res, out_dir=tmp_path / "own", dpi=40, theory=False, network="hex 15 x 15")
    assert all(title.startswith("hex 15 x 15, $N_W") for title in titles.values())
    several = dict(table, tissue=np.array(["voronoi-0", "voronoi-1"] * (len(table["p0"]) // 2)))
    res.config = dict(
        tissues=[dict(name=f"voronoi-{k}", n_cells=99, wound_cells=1) for k in (0, 1)]
    )
    res.table = several
    assert sf.network_descriptions(res, several) == {"voronoi": "Voronoi, 2 networks of 100 cells"}
    assert sf.network_descriptions(several, several) == {"voronoi": "Voronoi, 2 networks"}
    ax = va.plot_sweep_diagram(res.table | dict(tissue=np.array(["tissue-3"] * len(table["p0"]))))
    assert ax.get_title().startswith("$N_W = 1$")


def test_plot_functions_on_given_axes(tmp_path):
    from matplotlib.figure import Figure

    table, t, perim = synthetic_sweep(n_tissues=3, spread=0.05, seed=9)
    fig = Figure(figsize=(10, 8), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    assert va.plot_sweep_diagram(table, ax=axes[0], theory=False) is axes[0]
    va.plot_perimeter_traces(t, perim, table, ax=axes[1], lambda_w=0.5, p0=[3.02, 3.32, 3.62])
    th = va.closure_thresholds(table)
    fit = va.fit_threshold_line(*va.threshold_points(th))
    va.plot_threshold_fit(th, fit, ax=axes[2], theory=False)
    va.plot_closure_times(table, None, ax=axes[3], lambda_clo=fit, theory=False)
    fig.savefig(tmp_path / "all.png", dpi=60)
    assert (tmp_path / "all.png").stat().st_size > 10_000


def _fake_run(*, normalise_ok=True, measure="area"):
    """What `plot_perimeter` reads of a `SimResult`: a wound closing linearly, 3 T1s."""
    from types import SimpleNamespace

    import vmjax

    t = np.linspace(0.0, 2.0, 41)
    return SimpleNamespace(
        t=t,
        wound_perimeter=4.0 * (1.0 - 0.43 * t),
        wound_area=1.2 * (1.0 - 0.49 * t) ** 2,
        t1_events=((0.13, "t1", (1, 2)), (1.12, "t1", (3, 4)), (1.93, "t1", (5, 6))),
        closure_time=1.96,
        outcome="closed",
        params=vmjax.Params(gamma=1.0, p0=3.55, lambda_w=0.7),
        config=dict(closure_ratio=1 / 64, measure=measure),
    )


@pytest.mark.parametrize("normalise", [True, False])
def test_plot_perimeter_marks_t1_and_the_closure_threshold(normalise):
    """Each T1 is a vertical line (one artist, labelled once); the closure threshold is a
    visible line on the area's axis, labelled as an area threshold."""
    from matplotlib.collections import LineCollection

    run = _fake_run()
    ax = va.plot_perimeter(run, normalise=normalise)
    (t1,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    np.testing.assert_allclose([seg[0][0] for seg in t1.get_segments()], [0.13, 1.12, 1.93])
    assert t1.get_label().startswith("T1 events (3")
    area_ax = ax if normalise else [a for a in ax.figure.axes if a is not ax][0]
    (threshold,) = [ln for ln in area_ax.get_lines() if ln.get_label().startswith("closure:")]
    assert threshold.get_label().startswith("closure: area < 1/64 of initial")
    level = 1 / 64 * (1.0 if normalise else run.wound_area[0])
    np.testing.assert_allclose(threshold.get_ydata(), level)
    assert threshold.get_linewidth() >= 1.0 and area_ax.get_ylim()[0] < 0.0 < level
    labels = [text.get_text() for text in area_ax.get_legend().get_texts()]
    assert sum(label.startswith("T1") for label in labels) == 1
    assert any(label.startswith("closure: area") for label in labels)
    # Without T1 marks, and with a perimeter rule, drawn on the perimeter's axis.
    ax = va.plot_perimeter(_fake_run(measure="perimeter"), t1=False)
    assert not [c for c in ax.collections if isinstance(c, LineCollection)]
    (threshold,) = [ln for ln in ax.get_lines() if ln.get_label().startswith("closure:")]
    assert threshold.get_label().startswith("closure: perimeter < 1/64")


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
    # A closed run's line ends where its data end (no drop to 0), with a marker there; the
    # normalised curves start at 1.
    at = np.isclose(table["p0"], 3.5)
    ax = va.plot_perimeter_traces(t, perim[at], va.select(table, p0=3.5), lambda_w=1.5)
    (line,) = [ln for ln in ax.get_lines() if len(ln.get_ydata()) == t.size]
    y = np.asarray(line.get_ydata())
    data = perim[at][np.isclose(table["lambda_w"][at], 1.5)][0]
    last = np.flatnonzero(np.isfinite(y))[-1]
    assert last == np.flatnonzero(np.isfinite(data))[-1] < t.size - 1
    assert y[0] == pytest.approx(1.0) and y[last] == pytest.approx(data[last] / data[0])
    assert np.nanmin(y) > 0.1  # it ends near 1/8 of the initial perimeter, not at 0
    (ends,) = ax.collections
    np.testing.assert_allclose(ends.get_offsets(), [[t[last], y[last]]])


def test_perimeter_traces_say_how_many_values_are_shown():
    """A subset of the p0 is named in the title ("3 of 31 p0 values shown"); all are not."""
    table, t, perim = synthetic_sweep(seed=10)
    ax = va.plot_perimeter_traces(t, perim, table, lambda_w=0.5, p0=[3.02, 3.32, 3.62])
    assert f"(3 of {P0_GRID.size} $p_0$ values shown)" in ax.get_title()
    at = np.isclose(table["lambda_w"], 0.5)
    ax = va.plot_perimeter_traces(t, perim[at], va.select(table, lambda_w=0.5))
    assert "shown" not in ax.get_title()
    # Every line ends at its data's end: closed runs with a filled marker, opened ones (that
    # stopped before t_max) with a hollow one, one marker collection per outcome.
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert labels == ["wound closed (run ends)", "wound opened (run ends)"]
    outcome = table["outcome"][at]
    stopped = np.isfinite(perim[at][:, 0]) & ~np.isfinite(perim[at][:, -1])
    closed_pts, open_pts = (c.get_offsets() for c in ax.collections[:2])
    assert len(closed_pts) == np.sum(outcome == "closed")
    assert len(open_pts) == np.sum((outcome == "open") & stopped)
    for line in ax.get_lines()[: np.sum(at)]:
        y = np.asarray(line.get_ydata())
        assert not np.any(y[np.isfinite(y)] == 0.0)


def test_perimeter_traces_mean_stops_with_the_first_network():
    """With several networks the mean is drawn only while every network has data."""
    table, t, perim = synthetic_sweep(n_tissues=3, spread=0.05, seed=9)
    sub = va.select(table, p0=3.5, lambda_w=0.7)
    rows = np.flatnonzero(np.isclose(table["p0"], 3.5) & np.isclose(table["lambda_w"], 0.7))
    assert set(sub["outcome"]) == {"closed"}
    ax = va.plot_perimeter_traces(t, perim[rows], sub)
    mean = np.asarray(ax.get_lines()[len(rows)].get_ydata())
    first_end = min(np.flatnonzero(np.isfinite(p))[-1] for p in perim[rows])
    assert np.all(np.isfinite(mean[: first_end + 1])) and np.all(np.isnan(mean[first_end + 1 :]))


# ----------------------------------------------------------------------------------------------
# A threshold that does not depend on p0; runs that stop between two records.
# ----------------------------------------------------------------------------------------------


def test_a_flat_threshold_line_is_refused_or_flat():
    """Equal thresholds give a zero slope up to round-off (1e-15 here, which put B at
    -3e14): refused with what it means, or with `allow_flat` a flat line whose B is NaN."""
    import vmjax

    p0, lam, sigma = [2.9, 3.2, 3.5, 3.8], [0.45] * 4, [0.05] * 4
    with pytest.raises(vmjax.DataError, match="does not depend on p0 over the points"):
        va.fit_threshold_line(p0, lam, sigma)
    flat = va.fit_threshold_line(p0, lam, sigma, allow_flat=True)
    assert flat.A == 0.0 and flat.slope == 0.0 and np.isnan(flat.B) and np.isnan(flat.B_stderr)
    assert flat.A_stderr > 0 and np.isfinite(flat.A_stderr)
    np.testing.assert_allclose(flat([3.0, 3.6]), 0.45)
    lo, hi = flat.band(3.3)
    assert lo < 0.45 < hi
    # A real slope is untouched by `allow_flat`.
    line = va.fit_threshold_line(p0, [0.9, 0.6, 0.3, 0.0], sigma, allow_flat=True)
    assert line.B == pytest.approx(3.8) and line.A == pytest.approx(1.0)


def test_sweep_figures_of_a_flat_threshold_draw_what_they_can(tmp_path):
    """A threshold the same at every p0 (A = 0): the figures are drawn (the regime diagram
    without a line, the threshold fit with the flat one, the closure times against it), and
    the note says what a flat line means instead of "B = -a/b is undefined"."""
    table, t, perim = synthetic_sweep(a=0.0)
    th = va.closure_thresholds(table)
    assert np.unique(va.threshold_points(th)[1]).size == 1  # the same bracket at every p0
    report = va.sweep_figures(table, t, perim, tmp_path, dpi=60)
    _check_pngs(report, NAMES)
    note = report.skipped["threshold_line"]
    assert "does not depend on p0 over this range" in note and "B" in note
    assert "-a/b" not in note
    assert list(report.skipped) == ["threshold_line"]


def test_flat_threshold_figure_says_so_in_its_legend():
    from vmjax.analysis._sweep_figures import _label_flat

    table, _, _ = synthetic_sweep(a=0.0)
    th = va.closure_thresholds(table)
    flat = va.fit_threshold_line(*va.threshold_points(th), allow_flat=True)
    ax = va.plot_threshold_fit(th, flat, theory=False)
    _label_flat(ax, flat, 3.35)
    labels = [x.get_text() for x in ax.get_legend().get_texts()]
    assert any("$B$ undefined" in x for x in labels) and not any("nan" in x for x in labels)


def _fast_closer():
    """Three runs on a grid of records every 0.1: one closes at t = 0.05, before the first
    record after 0; one at 0.43, between records; one opens at t = 0.67."""
    t = np.round(np.arange(0.0, 1.0 + 1e-9, 0.1), 10)
    perim = np.full((3, t.size), np.nan)
    perim[:, 0] = 4.0
    perim[1, 1:5] = 4.0 - 6.0 * t[1:5]
    perim[2, 1:7] = 4.0 + 1.0 * t[1:7]
    table = dict(
        run=np.arange(3),
        gamma=np.full(3, 1.429),
        p0=np.array([3.7, 3.5, 3.3]),
        lambda_w=np.full(3, 2.0),
        tissue=np.array(["hex"] * 3),
        wound_cells=np.full(3, 10),
        t1=np.ones(3, dtype=bool),
        outcome=np.array(["closed", "closed", "open"]),
        closure_time=np.array([0.05, 0.43, np.nan]),
        t_final=np.array([0.05, 0.43, 0.67]),
        perimeter_final=np.array([0.5, 0.5, 4.67]),
        status=np.array(["ok"] * 3),
    )
    return t, perim, table


def test_perimeter_traces_mark_a_run_that_stops_between_records():
    """Each marker sits where its run stopped (the table's t_final, perimeter_final), not at
    its last record: a run closing before the first record after 0 has its marker (it was at
    t = 0, under every other line's start) and its line."""
    t, perim, table = _fast_closer()
    ax = va.plot_perimeter_traces(t, perim, table)
    closed, opened = ax.collections[:2]
    np.testing.assert_allclose(sorted(map(tuple, closed.get_offsets())),
                               [(0.05, 0.125), (0.43, 0.125)])  # fmt: skip
    np.testing.assert_allclose(opened.get_offsets(), [(0.67, 4.67 / 4.0)])
    # Each line is drawn on to its stop: the fast one from (0, 1) to (0.05, 0.125).
    ends = {round(float(np.asarray(ln.get_xdata())[np.isfinite(ln.get_ydata())][-1]), 9)
            for ln in ax.get_lines()}  # fmt: skip
    assert {0.05, 0.43, 0.67} <= ends
    # Without t_final and perimeter_final, the markers are at the last records.
    bare = {k: v for k, v in table.items() if k not in ("t_final", "perimeter_final")}
    ax = va.plot_perimeter_traces(t, perim, bare)
    np.testing.assert_allclose(sorted(map(tuple, ax.collections[0].get_offsets())),
                               [(0.0, 1.0), (0.4, 0.4)])  # fmt: skip


def test_perimeter_traces_legend_hides_no_marker():
    """The legend lies below the axes and their x label: inside ("best"), it covered the
    markers of the fastest-closing runs of the full N_W = 10 study, which end low and early."""
    t, perim, table = _fast_closer()
    ax = va.plot_perimeter_traces(t, perim, table)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(ax.figure)
    canvas.draw()  # the constrained layout, as when saved
    renderer = canvas.get_renderer()
    legend = ax.get_legend().get_window_extent(renderer)
    label = ax.xaxis.label.get_window_extent(renderer)
    assert legend.y1 <= label.y0 + 1e-6 and legend.y0 >= 0
    for c in ax.collections:
        for x, y in ax.transData.transform(c.get_offsets()):
            assert not legend.contains(x, y)
