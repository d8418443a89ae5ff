"""`reproduce`: the paper's Figs. 1-6 and fitted laws, regenerated and set beside the paper's."""

from __future__ import annotations

import csv
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Literal

import equinox as eqx
import numpy as np

from .._domains import ArgumentError
from .._plotting import new_axes, rc, save
from ._analysis import (
    as_paper,
    closure_law,
    fit_phi_w,
    line_summary,
    mean_field_line,
    n_invalid,
    reclassify,
    rows,
    t1_gap,
    t1_mask,
    threshold_line,
)
from ._folder import check_out, write_marker
from ._report import write_report
from ._studies import PAPER, STUDIES, Study

#: The sweeps' end time (tau_mu), as in the paper's protocol.
T_MAX = 10.0


class ReproduceResult(eqx.Module):
    """What [`vmjax.reproduce.reproduce`][] wrote.

    **Fields:**

    - `out`: the output folder.
    - `summary`: the content of `summary.json` (the laws, the studies, the figures, timings).
    - `figures`: figure name to PNG path.
    - `report`: the path of `REPORT.md`.
    """

    out: Path
    summary: dict
    figures: dict
    report: Path


def _log(progress: bool, msg: str) -> None:
    if progress:
        print(msg, file=sys.stderr, flush=True)


def _write_csv(path: Path, header: list[str], table: list[list]) -> None:
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(table)
    os.replace(tmp, path)


def _fig1(out: Path, tissues: dict) -> Path:
    """The three networks as wounded (Fig. 1), cells coloured by their number of sides."""
    from matplotlib.figure import Figure

    from ..mesh import plot_tissue

    with rc():
        fig = Figure(figsize=(4.2 * len(tissues), 4.8), layout="constrained")
        axes = np.atleast_1d(fig.subplots(1, len(tissues)))
        for ax, (name, (title, t)) in zip(axes, tissues.items(), strict=True):
            plot_tissue(t, ax=ax, title=title)
            legend = ax.get_legend()
            handles = legend.legend_handles if legend is not None else []
            labels = [x.get_text() for x in legend.get_texts()] if legend is not None else []
            if legend is not None:
                legend.remove()
            t.save(out / "data" / f"fig1_{name}.json")
        # One legend for the three panels (the colours are the paper's Fig. 1).
        fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), frameon=False)
        return Path(save(fig, out / "fig1_tissues.png", dpi=110))


def _fig2_fig3(out: Path) -> tuple[Path, Path]:
    """The mean-field energy landscapes (Fig. 2) and regime diagrams (Fig. 3), with the data."""
    from .. import theory as T
    from ..analysis import meanfield_energy_figure, meanfield_regimes_figure

    p0_values, lambdas, n_wound = (3.5, 3.6, 3.7, 3.75, 3.85), (0.0, 0.2), 10
    with rc():
        fig2 = meanfield_energy_figure(
            p0_values=p0_values, lambda_w_values=lambdas, n_wound=n_wound
        )
        p2 = Path(save(fig2, out / "fig2_energy.png", dpi=110))
        fig3 = meanfield_regimes_figure((1, 10))
        p3 = Path(save(fig3, out / "fig3_regimes.png", dpi=110))
    p_init = float(T.initial_wound_perimeter(n_wound=n_wound))
    x = np.linspace(0.0, 2.0, 201)
    table = []
    for lam in lambdas:
        for p0 in p0_values:
            e = np.asarray(T.free_energy(x * p_init, p0, lam, n_wound=n_wound))
            e0 = float(T.free_energy(0.0, p0, lam, n_wound=n_wound))
            table += [[p0, lam, n_wound, xi, ei - e0] for xi, ei in zip(x, e, strict=True)]
    _write_csv(
        out / "data" / "fig2_energy.csv",
        ["p0", "lambda_w", "n_wound", "p_w_over_p_w0", "F_minus_F0"],
        table,
    )
    table = []
    for n_w in (1, 10):
        d = T.regime_diagram_data(n_wound=n_w, resolution=81)
        codes = np.asarray(d["regime"]) if "regime" in d else None
        if codes is None:
            continue
        p0g, lamg = np.asarray(d["p0"]), np.asarray(d["lambda_w"])
        p0g, lamg = np.broadcast_arrays(*(np.meshgrid(p0g, lamg) if p0g.ndim == 1 else (p0g, lamg)))
        names = [T.regime_name(int(c)) for c in codes.ravel()]
        table += [[n_w, a, b, c] for a, b, c in zip(p0g.ravel(), lamg.ravel(), names, strict=True)]
    _write_csv(out / "data" / "fig3_regimes.csv", ["n_wound", "p0", "lambda_w", "regime"], table)
    return p2, p3


def _sweep(study: Study, mode: str, out: Path, resume: bool, progress: bool):
    from ..sweeps import sweep

    folder = out / "sweeps" / study.name
    tissues = study.tissues(mode)
    has = (folder / "runs.csv").exists()
    res = sweep(
        tissues,
        study.grid(mode),
        T_MAX,
        out=folder,
        resume=resume and has,
        progress=progress,
        dt=study.dt,
        invalid_tissue="continue",
        provenance=dict(study.network_settings(mode), study=study.name, mode=mode),
    )
    return tissues, res


def _accuracy_check(study: Study, res, tissues, n_p0: int = 3) -> dict:
    """The sweep's Euler step against an adaptive solve: a few of its runs with T1s (the
    smallest, middle and largest p0, each at the largest and the middle lambda_W) simulated
    again with Bosh3 at rtol 1e-7 on the first network, outcomes and closure times compared."""
    from ..dynamics import simulate
    from ..physics import Params

    table = res.table
    on = t1_mask(table, True) & (np.asarray(table["tissue"]).astype(str) == tissues[0].name)
    idx = np.flatnonzero(on)
    p0 = np.asarray(table["p0"], dtype=float)[idx]
    lam = np.asarray(table["lambda_w"], dtype=float)[idx]
    p0s = np.unique(p0)
    lams = np.unique(lam)
    picks = []
    for p in p0s[np.unique(np.linspace(0, p0s.size - 1, n_p0).round().astype(int))]:
        for lv in (lams[-1], lams[lams.size // 2]):
            hit = idx[np.isclose(p0, p) & np.isclose(lam, lv)]
            if hit.size and int(hit[0]) not in picks:
                picks.append(int(hit[0]))
    rows_out, agree, rel = [], 0, []
    for i in picks:
        params = Params(float(table["gamma"][i]), float(table["p0"][i]),
                              float(table["lambda_w"][i]))  # fmt: skip
        r = simulate(tissues[0].tissue, params, T_MAX, rtol=1e-7, atol=1e-9,
                           invalid_tissue="continue")  # fmt: skip
        same = r.outcome == str(table["outcome"][i])
        agree += same
        tc = float(table["closure_time"][i])
        if same and r.closure_time is not None and np.isfinite(tc):
            rel.append(abs(tc - r.closure_time) / r.closure_time)
        rows_out.append(dict(p0=params.p0, lambda_w=params.lambda_w,
                             sweep=str(table["outcome"][i]), adaptive=r.outcome,
                             sweep_closure=tc if np.isfinite(tc) else None,
                             adaptive_closure=r.closure_time))  # fmt: skip
    return dict(
        dt=study.dt,
        n_runs=len(picks),
        n_agree=int(agree),
        closure_rel_diff_max=float(max(rel)) if rel else None,
        runs=rows_out,
    )


def _study_figures(study: Study, res, mf: dict, law_on, law_off, out: Path) -> dict:
    """Figs. 4 (T1s on and off side by side), 5 and 6a of one study."""
    from ..analysis import plot_perimeter_traces, plot_sweep_diagram, plot_threshold_fit

    paths = {}
    table = res.table
    theory_kwargs = {k: v for k, v in mf.items() if k in ("rho", "rho_w")} or None
    with rc():
        fig = new_axes(figsize=(11.0, 4.4)).figure
        fig.clear()
        axes = fig.subplots(1, 2)
        for ax, t1 in zip(axes, (True, False), strict=True):
            sub = rows(table, t1_mask(table, t1))
            plot_sweep_diagram(as_paper(sub), ax=ax, theory_kwargs=theory_kwargs)
            paper = PAPER[study.name]
            p = np.unique(np.asarray(sub["p0"], dtype=float))
            lam = np.asarray(sub["lambda_w"], dtype=float)
            line = paper["A"] * (paper["B"] - p)
            keep = (line >= lam.min()) & (line <= lam.max())
            (h,) = ax.plot(p[keep], line[keep], color="C3", ls=":", lw=1.5,
                           label=f"paper {paper['equation']}")  # fmt: skip
            old = ax.get_legend()
            if old is not None:  # the figure's legend below the axes, with the paper's line
                handles = [*old.legend_handles, h]
                labels = [*(x.get_text() for x in old.get_texts()), h.get_label()]
                old.remove()
                ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.16),
                          ncols=2, frameon=False,
                          fontsize="small")  # fmt: skip
            bad = n_invalid(sub)
            note = f"\n{bad} of {len(sub['p0'])} runs passed through a folded cell" if bad else ""
            ax.set_title(f"{study.title}, T1s {'on' if t1 else 'off'}{note}")
        paths[f"fig4_{study.name}"] = Path(save(fig, out / f"fig4_{study.name}.png", dpi=110))

        on = t1_mask(table, True)
        sub = as_paper(rows(table, on))  # runs through a folded cell drawn as well
        closed = np.asarray(sub["outcome"]).astype(str) == "closed"
        lam = np.asarray(sub["lambda_w"], dtype=float)
        values = np.unique(np.round(lam, 9))
        split = [min(np.mean(closed[np.isclose(lam, v)]), 1 - np.mean(closed[np.isclose(lam, v)]))
                 for v in values]  # fmt: skip
        pick = float(values[int(np.argmax(split))])
        p0s = np.unique(np.round(np.asarray(sub["p0"], dtype=float), 9))
        shown = p0s[np.unique(np.linspace(0, p0s.size - 1, min(8, p0s.size)).round().astype(int))]
        ax = plot_perimeter_traces(
            res.t, np.asarray(res.perimeter)[on], sub, lambda_w=pick, p0=shown
        )
        ax.set_title(
            f"{study.title}, T1s on\nlambda_W = {pick:g}: {shown.size} of {p0s.size} p0 shown"
        )
        paths[f"fig5_{study.name}"] = Path(save(ax.figure, out / f"fig5_{study.name}.png", 110))

        fig = new_axes(figsize=(11.0, 4.4)).figure
        fig.clear()
        axes = fig.subplots(1, 2)
        for ax, t1, (th, line) in zip(axes, (True, False), (law_on, law_off), strict=True):
            if line is None:
                ax.text(0.5, 0.5, "no threshold line: fewer than 2 bracketed p0,\n"
                        "or the same threshold at every p0", ha="center")  # fmt: skip
                continue
            plot_threshold_fit(th, line, ax=ax, theory_kwargs=theory_kwargs)
            paper = PAPER[study.name]
            p = np.linspace(float(np.min(th["p0"])), float(np.max(th["p0"])), 50)
            label = f"paper {paper['equation']}: {paper['A']} ({paper['B']} - p0)"
            ax.plot(p, paper["A"] * (paper["B"] - p), color="C3", ls=":", lw=1.5, label=label)
            ax.legend(fontsize="x-small")
            ax.set_title(f"{study.title}, T1s {'on' if t1 else 'off'}")
        paths[f"fig6a_{study.name}"] = Path(save(fig, out / f"fig6a_{study.name}.png", dpi=110))
    return paths


def _fig6b(study: Study, res, law: dict, phi_w: float | None, mf: dict, out: Path) -> Path:
    from ..analysis import plot_closure_times

    table = res.table
    sub = rows(table, t1_mask(table, True))
    paper = PAPER["closure-time"]
    with rc():
        ax = plot_closure_times(
            sub,
            law["fit"],
            lambda_clo=np.asarray(sub["lambda_w"], dtype=float) - law["delta"],
            phi_w=1.0 if phi_w is None else phi_w,
            theory_kwargs={k: v for k, v in mf.items() if k in ("rho", "rho_w")} or None,
        )
        lo, hi = law["delta_range"]
        d = np.geomspace(lo, hi, 50)
        label = f"paper {paper['equation']}: {paper['C']} delta^-{paper['D']}"
        ax.plot(d, paper["C"] * d ** (-paper["D"]), color="C3", ls=":", lw=1.5, label=label)
        ax.legend(fontsize="x-small")
        phi = "1 (not fitted)" if phi_w is None else f"{phi_w:.3g} (fitted to the curves)"
        ax.set_title(
            f"{study.title}, T1s on: {law['n_points']} closed runs fitted,\n"
            f"{law['n_cut_off']} cut off by t_max = {T_MAX:g}; mean-field phi_W = {phi}",
            fontsize="small",
        )
        return Path(save(ax.figure, out / f"fig6b_{study.name}.png", dpi=110))


def _study(study: Study, mode: str, out: Path, resume: bool, progress: bool) -> tuple:
    """Run one study's sweep and its fits; returns `(summary, figures, tissues)`."""
    t0 = time.perf_counter()
    tissues, res = _sweep(study, mode, out, resume, progress)
    t_sweep = time.perf_counter() - t0
    mf = study.mean_field(tissues)
    # Runs that passed through a folded cell count by their outcome, as without a fold watch
    # (the paper's); the line of the valid runs alone is a variant.
    table = as_paper(res.table)
    on, off = t1_mask(table, True), t1_mask(table, False)
    law_on, law_off = threshold_line(rows(table, on)), threshold_line(rows(table, off))
    t_grid, area = np.asarray(res.t), np.asarray(res.area)
    variants = {}
    for name, kw in (
        ("t_max_5", dict(t_max=5.0)),
        ("t_max_8", dict(t_max=8.0)),
        ("closed_at_1_16", dict(ratio=1.0 / 16.0)),
        ("closed_at_1_8", dict(ratio=1.0 / 8.0)),
    ):
        variants[name] = line_summary(
            threshold_line(reclassify(rows(table, on), t_grid, area[on], **kw))[1]
        )
    variants["valid_runs_only"] = line_summary(threshold_line(rows(res.table, on))[1])
    accuracy = _accuracy_check(study, res, tissues)
    th_on = law_on[0]
    above = np.asarray(th_on["kind"]).astype(str) == "above"
    if "is_mean" in th_on and np.any(th_on["is_mean"]):
        above &= np.asarray(th_on["is_mean"], dtype=bool)
    summary = dict(
        title=study.title,
        wound_cells=study.wound_cells,
        above_range=dict(
            n_p0=int(np.sum(above)),
            p0_max=float(np.max(th_on["p0"][above])) if above.any() else None,
            lambda_max=float(max(study.grid(mode)["lambda_w"])),
        ),
        n_runs=len(res),
        n_networks=len(tissues),
        grid={k: v for k, v in study.grid(mode).items()},
        outcomes=res.counts(),
        n_invalid=n_invalid(res.table),
        t_max=T_MAX,
        n_runs_with_t1=int(np.sum(np.asarray(res.table["n_t1"])[t1_mask(res.table, True)] > 0)),
        accuracy_check=accuracy,
        sweep_s=round(t_sweep, 2),  # this call's (a resumed, finished sweep is only read)
        paper=dict(PAPER[study.name]),
        t1_on=line_summary(law_on[1]),
        t1_off=line_summary(law_off[1]),
        mean_field=dict(mean_field_line(study.gamma, mf), **mf),
        variants=variants,
        t1_off_minus_on=t1_gap(law_on[0], law_off[0]),
    )
    figures = _study_figures(study, res, mf, law_on, law_off, out)
    _write_csv(
        out / "data" / f"thresholds_{study.name}.csv",
        ["t1", "p0", "tissue", "kind", "lambda_lo", "lambda_hi", "lambda_clo", "sigma"],
        [
            [
                t1,
                *(
                    th[k][i]
                    for k in (
                        "p0",
                        "tissue",
                        "kind",
                        "lambda_lo",
                        "lambda_hi",
                        "lambda_clo",
                        "sigma",
                    )
                ),
            ]  # fmt: skip
            for t1, (th, _) in ((True, law_on), (False, law_off))
            for i in range(len(th["p0"]))
        ],
    )
    extra = {}
    if study.name == "hex-nw1" and law_on[1] is not None:
        law = closure_law(rows(res.table, on), law_on[1], T_MAX)
        perim = np.asarray(res.perimeter)[on]
        # Valid runs only: a run through a folded cell has no meaningful perimeter curve.
        _, phi = fit_phi_w(rows(res.table, on), t_grid, perim, tissues[0].tissue, mf)
        mf_d = _mean_field_exponent(law, mf, study.gamma, rows(table, on))
        extra = dict(
            closure_time=dict(
                paper=dict(PAPER["closure-time"]),
                **{k: v for k, v in law.items() if k not in ("fit", "delta", "use")},
                mean_field=dict(phi, **mf_d),
            )
        )
        if law.get("fit") is not None:
            figures[f"fig6b_{study.name}"] = _fig6b(study, res, law, phi["phi_w"], mf, out)
    return dict(summary, **extra), figures, tissues


def _mean_field_exponent(law: dict, mf: dict, gamma: float, table: dict) -> dict:
    """The mean field's closure times over the same excess tensions as the simulated runs, at
    the median p0, fitted with the same power law (the mean field itself diverges only
    logarithmically at its threshold, Eq. 12): an effective exponent to set beside D."""
    from ..analysis import fit_closure_times, mean_field_closure_time, theory_threshold

    if law.get("fit") is None or "use" not in law:
        return dict(D_effective=None)
    p0 = float(np.median(np.asarray(table["p0"], dtype=float)[law["use"]]))
    lam_mf = max(float(theory_threshold(p0, gamma, **mf)), 0.0)
    d = np.geomspace(*law["delta_range"], 20)
    kw = dict(gamma=gamma, **mf)
    tau = mean_field_closure_time(np.full_like(d, p0), lam_mf + d, **kw)
    ok = np.isfinite(tau) & (tau > 0)
    if ok.sum() < 3:
        return dict(D_effective=None)
    f = fit_closure_times(d[ok], tau[ok], lambda_clo=0.0)
    return dict(D_effective=float(f.D), C_effective_tau=float(f.C), at_p0=p0)


def reproduce(
    out: str | os.PathLike = "reproduce",
    *,
    mode: Literal["quick", "full"] = "quick",
    resume: bool = False,
    progress: bool = True,
    studies: tuple[Study, ...] = STUDIES,
) -> ReproduceResult:
    """Regenerate the paper's Figs. 1-6 and fitted laws, and write `REPORT.md` and
    `summary.json` setting each law's printed value beside vmjax's fit (with standard errors)
    and the mean-field prediction (`docs/reproduce.md`).

    The studies (`vmjax.reproduce.STUDIES`): the hexagonal network (225 cells) with N_W = 1 and
    10 and Voronoi networks with N_W = 1, each swept over (p0, lambda_W) with T1s on and off to
    t_max = 10, Euler dt = 0.01 (the sweep defaults; 0.002 for N_W = 10, `Study.dt`), a
    sample of each study's runs checked against an adaptive solve. `mode="quick"` (default)
    takes coarser grids and 3 Voronoi networks (about 1,450 runs); `"full"` the
    paper's resolution and 10 networks (about 9,900). Every figure is a PNG in `out`, the data
    behind it in `out/data/` (CSV, tissues as JSON) and the sweeps in `out/sweeps/<study>/`,
    written as they run: `resume=True` continues an interrupted call (finished sweeps are read
    back). `out/reproduce.json` records the mode and studies of the call that wrote the
    folder: a later call writes there only with the same (`resume` to continue its sweeps),
    and never into a folder holding anything else.

    The model is never tuned towards the printed values: where they differ, the report says by
    how much and what the measured variations (a shorter t_max, another definition of
    "closed", T1s off) move.

    **Arguments:**

    - `out`: the output folder (created): new, empty, or the folder of a `reproduce` call of
      the same mode and studies.
    - `mode`: `"quick"` or `"full"`.
    - `resume`: continue the `reproduce` run in `out` (its mode and studies must match).
    - `progress`: a progress line per stage and the sweeps' progress bars on stderr.
    - `studies`: the studies of Figs. 4-6 (default `STUDIES`; smaller ones for a test). Each
      study's `name` must be a key of `PAPER`; the first three are drawn in Fig. 1.

    **Returns:**

    A [`vmjax.reproduce.ReproduceResult`][].

    **Raises:**

    - `vmjax.ArgumentError`, before anything runs or is written: an unknown `mode`; a study
      without a printed law; an `out` that cannot be written, holds anything but a
      `reproduce` run of this mode and these studies, or holds its sweeps without `resume`;
      `resume` without such a run in `out`.
    """
    import jax

    from .. import __version__

    if mode not in ("quick", "full"):
        raise ArgumentError("mode", mode, "must be 'quick' or 'full'")
    for study in studies:
        if study.name not in PAPER:
            raise ArgumentError(
                "studies",
                ArgumentError.NO_VALUE,
                f"study {study.name!r}: no printed law to compare ({sorted(PAPER)})",
            )
    out = Path(out)
    write_marker(out, check_out(out, mode, resume, studies))
    (out / "data").mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    figures: dict[str, Path] = {}
    timings: dict[str, float] = {}

    _log(progress, f"[1/{2 + len(studies)}] Fig. 1: the networks")
    t0 = time.perf_counter()
    figures["fig1_tissues"] = _fig1(
        out,
        {
            s.name: (
                s.title + (" (seed 0)" if s.network == "voronoi" else ""),
                s.tissues(mode)[0].tissue,
            )  # fmt: skip
            for s in studies[:3]
        },
    )
    _log(progress, f"[2/{2 + len(studies)}] Figs. 2-3: the mean-field energy and regimes")
    figures["fig2_energy"], figures["fig3_regimes"] = _fig2_fig3(out)
    timings["figs_1_3_s"] = round(time.perf_counter() - t0, 2)

    done = {}
    for k, study in enumerate(studies):
        _log(
            progress,
            f"[{3 + k}/{2 + len(studies)}] Figs. 4-6, {study.title}: {study.n_runs(mode)} runs "
            "(T1s on and off)",
        )
        t0 = time.perf_counter()
        summary, figs, _ = _study(study, mode, out, resume, progress)
        figures.update(figs)
        done[study.name] = summary
        timings[f"{study.name}_s"] = round(time.perf_counter() - t0, 2)
    timings["total_s"] = round(time.perf_counter() - t_start, 2)
    summary = dict(
        mode=mode,
        t_max=T_MAX,
        studies=done,
        figures={k: os.path.relpath(v, out) for k, v in figures.items()},
        timings=timings,
        versions=dict(
            vmjax=__version__,
            jax=jax.__version__,
            python=platform.python_version(),
            machine=f"{platform.machine()}, {os.cpu_count()} CPUs, {jax.default_backend()}",
        ),
    )
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    os.replace(tmp, out / "summary.json")
    report = write_report(out / "REPORT.md", summary)
    return ReproduceResult(out=out, summary=summary, figures=figures, report=report)
