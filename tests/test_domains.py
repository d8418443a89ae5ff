"""The validation layer (`vmjax._domains`): the API refuses values outside their documented
domains with an `ArgumentError` (a `ValueError`) naming the argument, and every domain is
documented."""

import re
from pathlib import Path

import numpy as np
import pytest

import vmjax
from vmjax._domains import DOMAINS, ArgumentError

HEX = vmjax.make_wound(vmjax.hexagonal_tissue(5, 5), 1)
P = vmjax.Params(1.429, 3.7, 0.3)


def _simulate(**kw):
    return vmjax.simulate(HEX, P, kw.pop("t_max", 1.0), **kw)


def _sweep(**kw):
    grid = kw.pop("grid", dict(p0=[3.7], lambda_w=[0.3]))
    return vmjax.sweep(HEX, grid, kw.pop("t_max", 1.0), **kw)


CASES = [
    (_simulate, dict(t_max=0), "t_max"),
    (_simulate, dict(t_max=np.nan), "t_max"),
    (_simulate, dict(rtol=-1), "rtol"),
    (_simulate, dict(rtol=2), "rtol"),
    (_simulate, dict(atol=0), "atol"),
    (_simulate, dict(solver="euler", dt=5), "dt"),
    (_simulate, dict(solver="euler", dt=0.5), "dt"),  # unstable from the first step
    (_simulate, dict(solver="rk4"), "solver"),
    (_simulate, dict(l_min=0), "l_min"),
    (_simulate, dict(l_min=0.03, l_new=0.02), "l_new"),
    (_simulate, dict(closure_ratio=1.5), "closure_ratio"),
    (_simulate, dict(open_ratio=1), "open_ratio"),
    (_simulate, dict(save_every=-1), "save_every"),
    (_simulate, dict(max_steps=0), "max_steps"),
    (_simulate, dict(max_segments=0), "max_segments"),
    (_simulate, dict(measure="volume"), "measure"),
    (_simulate, dict(dtype="float16"), "dtype"),
    (_simulate, dict(dtype="float32", rtol=1e-9), "rtol"),
    (_simulate, dict(invalid_tissue="maybe"), "invalid_tissue"),
    (_sweep, dict(grid=dict(p0=[-3])), "p0"),
    (_sweep, dict(grid=dict(lambda_w=[1e308])), "lambda_w"),
    (_sweep, dict(grid=dict(gamma=[500])), "gamma"),
    (_sweep, dict(slots=0), "slots"),
    (_sweep, dict(steps_per_round=0), "steps_per_round"),
    (_sweep, dict(t_max=-1), "t_max"),
    (lambda: vmjax.hexagonal_tissue(0, 5), {}, "rows"),
    (lambda: vmjax.hexagonal_tissue(3000, 3000), {}, "rows"),  # memory
    (lambda: vmjax.voronoi_tissue(3), {}, "n_cells"),
    (lambda: vmjax.voronoi_tissue(10, seed=-1), {}, "seed"),
    (lambda: vmjax.voronoi_tissue(10, lloyd_iterations=-1), {}, "lloyd_iterations"),
]


@pytest.mark.parametrize("fn, kw, name", CASES, ids=[f"{c[2]}-{i}" for i, c in enumerate(CASES)])
def test_api_arguments_outside_their_domain(fn, kw, name):
    with pytest.raises(ArgumentError) as e:
        fn(**kw)
    assert e.value.argument == name
    assert isinstance(e.value, ValueError)
    assert str(e.value).startswith(name)


@pytest.mark.parametrize("name", ["p0", "lambda_w", "gamma"])
def test_model_parameters_in_their_physical_range(name):
    bad = dict(p0=12.0, lambda_w=-1.0, gamma=200.0)[name]
    params = vmjax.Params(**{**dict(gamma=1.429, p0=3.7, lambda_w=0.3), name: bad})
    with pytest.raises(ArgumentError, match=name):
        vmjax.simulate(HEX, params, 0.2)
    # The opt-in lifts the physical range (not finiteness, nor gamma >= 0).
    r = vmjax.simulate(HEX, params, 0.2, allow_unphysical=True)
    assert r.outcome in ("closed", "open", "partial", "failed")


def test_per_cell_parameters_are_checked_element_by_element():
    p0 = np.full(HEX.n_cells, 3.7)
    p0[3] = 20.0
    with pytest.raises(ArgumentError, match="p0 = 20"):
        vmjax.simulate(HEX, vmjax.Params(1.429, p0, 0.3), 0.2)


def test_stiff_parameters_fail_fast_and_say_which():
    """An adaptive run that would need more than its step budget fails before it starts, and
    names the parameter that makes it stiff."""
    p = vmjax.Params(1.429, 3.7, 1e8)
    r = vmjax.simulate(HEX, p, 10.0, allow_unphysical=True, max_steps=1000)
    assert r.outcome == "failed" and r.n_steps == 0
    assert "lambda_w = 1e+08" in r.status and "steps" in r.status
    assert r.status.startswith(vmjax.RESULTS[vmjax.RESULTS.stiff])


def test_every_domain_is_documented():
    """docs/simulate.md holds the table of every argument made from DOMAINS, as it is now
    (`python docs/make_tables.py` regenerates it)."""
    import importlib.util

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("make_tables", root / "docs" / "make_tables.py")
    make_tables = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_tables)
    text = (root / "docs" / "simulate.md").read_text()
    assert make_tables.render(text) == text, "docs/simulate.md is stale: python docs/make_tables.py"
    rows = set(re.findall(r"^\| `([a-z0-9_]+)` \|", text, flags=re.M))
    assert set(DOMAINS) <= rows, sorted(set(DOMAINS) - rows)
