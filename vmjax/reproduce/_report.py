"""`REPORT.md`: the paper's printed laws beside vmjax's fits and the mean field, each gap said
in a sentence, from the numbers of `summary.json` (nothing here is written by hand per law)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def _pm(x, err, digits: int = 3) -> str:
    if x is None:
        return "n/a"
    if err is None:
        return f"{x:.{digits}f}"
    return f"{x:.{digits}f} ± {err:.{digits}f}"


def _line(s: dict) -> str:
    if s.get("A") is None:
        return "no line (fewer than 2 bracketed p0)"
    return f"{_pm(s['A'], s.get('A_stderr'))} ({_pm(s['B'], s.get('B_stderr'))} − p0)"


def b_at_long_times(st: dict) -> float | None:
    """B extrapolated to t_max -> infinity, linearly in 1/t_max through the lines at
    t_max = 5, 8 and the sweep's own (a rough estimate: the thresholds are censored by t_max)."""
    pts = [(1.0 / 5.0, st["variants"].get("t_max_5", {}).get("B")),
           (1.0 / 8.0, st["variants"].get("t_max_8", {}).get("B")),
           (1.0 / st["t_max"], st["t1_on"].get("B"))]  # fmt: skip
    pts = [(x, y) for x, y in pts if y is not None]
    if len(pts) < 2:
        return None
    x, y = (np.array(v) for v in zip(*pts, strict=True))
    slope, intercept = np.polyfit(x, y, 1)
    return float(intercept)


def explain_line(name: str, st: dict) -> str:
    """A few sentences on the gap between the printed threshold line and vmjax's, from the
    measured variations of the protocol."""
    paper, on, mf = st["paper"], st["t1_on"], st["mean_field"]
    if on.get("B") is None:
        return "The sweep brackets fewer than two thresholds: no line to compare."
    gap = paper["B"] - on["B"]
    parts = [
        f"vmjax's line crosses zero at p0 = {on['B']:.3f} ± {on['B_stderr']:.3f}, "
        f"{-gap:+.3f} from the printed {paper['B']} (the mean field: {mf['B']:.3f}); its "
        f"slope is {on['A'] / mf['A']:.2f}x the mean field's, the printed one "
        f"{paper['A'] / mf['A']:.2f}x."
    ]
    above = st.get("above_range", {})
    if above.get("n_p0"):
        parts.append(
            f"At {above['n_p0']} p0 (up to {above['p0_max']:g}) no lambda_W up to "
            f"{above['lambda_max']:g} closes the wound by t_max, so the line rests on the "
            f"{on['n_points']} bracketed p0 above them and says nothing below."
        )
    chi2 = on.get("chi2_dof")
    if chi2 is not None and chi2 > 4:
        parts.append(
            f"The thresholds are not on a line (chi^2/dof = {chi2:.1f} with the bracket "
            "half-widths as errors): the line is a summary, Fig. 4 shows their shape."
        )
    moves = []
    for key, what in (
        ("t_max_5", "ending at t_max = 5"),
        ("t_max_8", "at t_max = 8"),
        ("closed_at_1_16", "'closed' at 1/16 of the initial area instead of 1/64"),
        ("closed_at_1_8", "at 1/8"),
        ("valid_runs_only", "leaving out the runs that passed through a folded cell"),
    ):
        v = st["variants"].get(key, {})
        if v.get("B") is not None and (key != "valid_runs_only" or st.get("n_invalid")):
            if key == "valid_runs_only":
                what += f", a line through {v.get('n_points')} bracketed p0"
            moves.append((what, v["B"] - on["B"]))
    off = st["t1_off"]
    if off.get("B") is not None:
        moves.append(("T1s off", off["B"] - on["B"]))
    if moves:
        parts.append(
            "On the same runs B moves by " + ", ".join(f"{m:+.3f} ({w})" for w, m in moves) + "."
        )
    b_inf = b_at_long_times(st)
    if b_inf is not None:
        parts.append(f"Extrapolated to long runs (linear in 1/t_max) B would be about {b_inf:.3f}.")
    candidates = list(moves) + ([("long runs", b_inf - on["B"])] if b_inf is not None else [])
    toward = [(w, m) for w, m in candidates if m * gap > 0]
    best = max((abs(m) for _, m in toward), default=0.0)
    # The variation that leaves the least of the gap (it may overshoot).
    closest = min(toward, key=lambda wm: abs(gap - wm[1]), default=None)
    err = on.get("B_stderr") or 0.0
    if abs(gap) <= 2 * err:
        parts.append("The printed value is within two standard errors.")
    elif closest is not None and abs(gap - closest[1]) <= 0.5 * abs(gap):
        parts.append(
            f"One variation ({closest[0]}) goes most of the way to the printed value: the "
            "paper's runs may have differed in that choice."
        )
    elif closest is not None and abs(closest[1]) > abs(gap):
        parts.append(
            f"The variations that move B towards the printed value overshoot it ({closest[0]}: "
            f"{closest[1]:+.3f} against a gap of {gap:+.3f}): a choice between them and the "
            "stated protocol might give the printed line, but none tried here does."
        )
    else:
        parts.append(
            f"No measured variation moves B towards the printed value by more than "
            f"{best:.3f}, {best / abs(gap):.0%} of the gap: the stated model with the stated "
            "protocol does not give the printed line; it would need what the paper does not "
            "state (a relaxation before wounding, a larger network, a looser definition of "
            "'closed' than any tried here) or a different model."
        )
    gap_t1 = st.get("t1_off_minus_on", {})
    if gap_t1.get("mean") is not None and st.get("n_runs_with_t1") == 0:
        parts.append(
            "No run with T1s on has a T1 before its wound closes or opens, so T1s on and off "
            "are the same runs."
        )
    elif gap_t1.get("mean") is not None:
        parts.append(
            f"With T1s off the thresholds differ by {gap_t1['mean']:+.3f} on average "
            f"({gap_t1['min']:+.3f} to {gap_t1['max']:+.3f} over {gap_t1['n_p0']} p0) from "
            "T1s on."
        )
    acc = st.get("accuracy_check", {})
    if acc.get("n_runs"):
        worst = acc.get("closure_rel_diff_max")
        parts.append(
            f"Against an adaptive solve (Bosh3, rtol 1e-7) {acc['n_agree']} of {acc['n_runs']} "
            f"sampled runs (the largest and middle lambda_W) have the same outcome with the "
            f"sweep's Euler step dt = {acc['dt']:g}"
            + (f", closure times within {worst:.1%}." if worst is not None else ".")
        )
    if st.get("n_invalid"):
        parts.append(
            f"{st['n_invalid']} of {st['n_runs']} runs passed through a folded cell (vmjax's "
            "fold watch; the paper reports no such check) and are counted by their outcome."
        )
    return " ".join(parts)


def explain_closure(ct: dict) -> str:
    """The closure-time law against the printed Eq. 21 and the mean field."""
    if ct.get("D") is None:
        return "Too few closed runs above the threshold line to fit the law."
    paper, mf = ct["paper"], ct.get("mean_field", {})
    parts = [
        f"vmjax's exponent D = {ct['D']:.2f} ± {ct['D_stderr']:.2f} against the printed "
        f"{paper['D']}, from {ct['n_points']} closed runs with delta in "
        f"[{ct['delta_range'][0]:.3g}, {ct['delta_range'][1]:.3g}]; {ct['n_cut_off']} runs "
        f"above the simulated threshold line did not close by t_max = {ct['t_max']:g} and are "
        f"left out, {ct['n_at_or_below_line']} closed at or below it."
    ]
    free = ct.get("free_shift", {})
    if free.get("D") is not None and free.get("converged"):
        why = (
            "the censoring by t_max puts the simulated line above the true one"
            if free["shift"] < 0
            else "the fit puts the threshold above the simulated line"
        )
        text = (
            f"Freeing a common shift of the threshold line ({why}) gives D = {free['D']:.2f} "
            f"at a shift of {free['shift']:+.3f}"
        )
        spread = max(ct.get("D_stderr") or 0.0, free.get("D_stderr") or 0.0)
        if abs(free["D"] - ct["D"]) > spread:
            text += (
                ": the exponent is not pinned down by these data, since it moves with where "
                "delta is measured from by more than either fit's error"
            )
        parts.append(text + ".")
    if mf.get("D_effective") is not None:
        parts.append(
            f"The mean field diverges only logarithmically at its threshold; over the same "
            f"excess tensions its closure times follow an effective D = {mf['D_effective']:.2f}."
        )
    if mf.get("phi_w") is not None:
        parts.append(
            f"Its friction phi_W fitted to {mf['n_curves']} simulated perimeter curves at "
            f"p0 = {mf['p0']:g} is {mf['phi_w']:.3g} (range {mf['phi_w_range'][0]:.3g}-"
            f"{mf['phi_w_range'][1]:.3g}): the time unit that puts the mean field on the "
            "simulations' axes in Fig. 6b."
        )
    return " ".join(parts)


def write_report(path: Path, summary: dict) -> Path:
    """Write `REPORT.md` from `summary`; returns its path."""
    studies = summary["studies"]
    lines = [
        "# vmjax reproduce: the paper's laws against the stated model",
        "",
        f"Mode `{summary['mode']}`, t_max = {summary['t_max']:g} tau_mu, explicit Euler "
        f"(the step of each study below); {summary['versions']['machine']}; total "
        f"{summary['timings']['total_s']:.0f} s. Thresholds are bracketed from the outcomes "
        "on the (p0, lambda_W) grid and fitted with lambda_clo = A (B - p0), with standard "
        "errors; the mean field is Eq. 10. The model is the paper's as stated; nothing is "
        "tuned towards the printed values.",
        "",
        "Terms: B is the p0 at which the threshold line reaches lambda_W = 0, A its slope; a "
        "threshold is *bracketed* at a p0 when the grid has a lambda_W that does not close "
        "below one that does (the midpoint, half the gap as its error); delta = lambda_W - "
        "lambda_clo(p0) is the excess tension; phi_W the mean field's friction (its time "
        "unit, Eq. 13); the *fold watch* flags runs in which a cell folds over itself (its area "
        "is then meaningless). Protocol: networks wounded as built (no relaxation), "
        + ", ".join(
            f"{st['title'].split(',')[0]} N_W = {st.get('wound_cells', '?')}: "
            f"{st['n_networks']} network{'s' if st['n_networks'] > 1 else ''}, "
            f"dt = {st.get('accuracy_check', {}).get('dt', 0.01):g}"
            for st in studies.values()
        )
        + "; `docs/reproduce.md` has the rest.",
        "",
        "| law | paper | vmjax, T1s on | vmjax, T1s off | mean field | runs |",
        "|---|---|---|---|---|---|",
    ]
    for st in studies.values():
        p = st["paper"]
        mf = st["mean_field"]
        lines.append(
            f"| {p['equation']}: {st['title']} | {p['A']} ({p['B']} − p0) | {_line(st['t1_on'])} "
            f"| {_line(st['t1_off'])} | {mf['A']:.3f} ({mf['B']:.3f} − p0) | {st['n_runs']} |"
        )
    ct = studies.get("hex-nw1", {}).get("closure_time")
    if ct:
        p = ct["paper"]
        vm = (
            f"{_pm(ct['C'], ct['C_stderr'])} delta^−({_pm(ct['D'], ct['D_stderr'], 2)})"
            if ct.get("D") is not None
            else "n/a"
        )
        mfd = ct.get("mean_field", {}).get("D_effective")
        mf = "log divergence" + (f"; effective D = {mfd:.2f}" if mfd is not None else "")
        lines.append(
            f"| {p['equation']}: closure time, hexagonal N_W = 1 | {p['C']} delta^−{p['D']} "
            f"| {vm} | | {mf} | {ct['n_points']} fitted |"
        )
    lines += ["", "## What differs, and why", ""]
    for name, st in studies.items():
        lines += [f"**{st['paper']['equation']} ({st['title']}).** {explain_line(name, st)}", ""]
    if ct:
        lines += [f"**{ct['paper']['equation']} (closure time).** {explain_closure(ct)}", ""]
    lines += ["## Runs", "", "| study | runs | networks | outcomes | sweep time (s) |",
              "|---|---|---|---|---|"]  # fmt: skip
    for name, st in studies.items():
        oc = ", ".join(f"{k} {v}" for k, v in sorted(st["outcomes"].items()))
        lines.append(f"| {name} | {st['n_runs']} | {st['n_networks']} | {oc} | {st['sweep_s']} |")
    lines += ["", "## Figures", ""]
    captions = {
        "fig1": "the wounded networks, cells coloured by their number of sides",
        "fig2": "the mean-field free energy against the wound perimeter (N_W = 10)",
        "fig3": "the mean-field regime diagrams (N_W = 1 and 10)",
        "fig4": "outcomes on the (p0, lambda_W) grid, T1s on and off, fitted line, Eq. 10 "
        "and the printed line",
        "fig5": "normalised wound perimeter traces",
        "fig6a": "bracketed thresholds, the fitted line with its 2-sigma band, Eq. 10 and the "
        "printed line",
        "fig6b": "closure times against delta, the power-law fit, Eq. 21 and the mean field",
    }
    for k, v in summary["figures"].items():
        lines.append(f"- `{v}`: {captions.get(k.split('_')[0], k)}")
    lines += [
        "",
        "The data behind each figure are in `data/` (CSV; the tissues as JSON) and the sweeps "
        "in `sweeps/<study>/` (`runs.csv`, `traces.npz`, `sweep.json`).",
        "",
    ]
    tmp = path.with_suffix(".tmp")
    tmp.write_text("\n".join(lines))
    os.replace(tmp, path)
    return path
