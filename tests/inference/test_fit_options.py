"""The options of `vmjax.fit`: one definition each (name, default, domain, doc), grouped by
concern; the flat keywords are a thin front over the same objects; bad values are refused."""

import dataclasses

import pytest

import vmjax
from vmjax.inference import (
    DataOptions,
    FitOptions,
    ModelOptions,
    NoiseOptions,
    ProfileOptions,
    SolverOptions,
    StartOptions,
)
from vmjax.inference._options import OPTION_GROUPS, option_table

# Every keyword `vmjax.fit` took before the options were grouped, with a valid value.
FLAT = dict(
    model="meanfield",
    fit=("p0",),
    fixed=dict(gamma=1.0),
    start=dict(p0=3.4),
    n_starts=2,
    bounds=dict(p0=(3.0, 4.0)),
    time_unit="min",
    t_offset="fit",
    cell_area=4.0,
    normalise=True,
    t_start=0.5,
    t_end=7.0,
    n_cells=100,
    n_wound=2,
    rho=0.07,
    rho_w=0.06,
    rtol=1e-7,
    max_iterations=50,
    max_rerecords=10,
    seed=3,
    allow_unphysical=True,
)
# The options the laboratory fits added (issue 18), with valid values.
NEW = dict(
    tension="ramp",
    compare=("constant", "ramp"),
    noise="rel",
    per_curve=("scale",),
    length_unit="um",
    max_starts=4,
    profile=("p0", "t_on"),
    profile_points=9,
)


def test_every_flat_keyword_lands_in_one_group():
    opts = FitOptions.create(**FLAT, t1=False, l_min=0.02)
    table = option_table()
    for key, value in FLAT.items():
        group, _ = table[key]
        assert getattr(getattr(opts, group), key) == value, key
    assert opts.simulate == dict(t1=False, l_min=0.02)  # the rest goes to `simulate`
    # The groups are the concerns of STYLE.md: model, data and units, noise, starts, solver,
    # and the profiles computed after a fit.
    assert set(OPTION_GROUPS) == {"model", "data", "noise", "starts", "solver", "profiles"}
    assert opts.fitted_names() == ("p0", "time_scale", "t_offset")
    new = FitOptions.create(**NEW)
    for key, value in NEW.items():
        group, _ = table[key]
        assert getattr(getattr(new, group), key) == value, key


def test_tension_and_default_parameters():
    """The tension follows the parameters named; each has its default parameters; a compared
    tension keeps its own."""
    assert FitOptions.create().fitted_names() == ("p0", "lambda_w")
    ramp = FitOptions.create(tension="ramp")
    assert ramp.fitted_names() == ("p0", "lambda_1", "t_on", "t_ramp")
    assert FitOptions.create(fit=("p0", "t_on")).tension() == "ramp"
    assert FitOptions.create(fixed=dict(t_ramp=0.5)).tension() == "ramp"
    both = FitOptions.create(compare=("constant", "ramp"), fit=("gamma", "p0", "lambda_0"))
    assert both.for_tension("constant").fitted_names() == ("gamma", "p0", "lambda_w")
    assert both.for_tension("ramp").fitted_names() == ("gamma", "p0", "lambda_0")
    with pytest.raises(vmjax.ArgumentError, match="takes no ramp parameter"):
        FitOptions.create(tension="constant", fit=("t_on",)).fitted_names()
    with pytest.raises(vmjax.ArgumentError, match="is the constant tension"):
        FitOptions.create(tension="ramp", fit=("lambda_w",)).fitted_names()
    with pytest.raises(vmjax.ArgumentError, match="not also a common one"):
        FitOptions.create(per_curve=("t_offset",), fit=("p0", "t_offset")).fitted_names()
    with pytest.raises(vmjax.ArgumentError, match="already removes"):
        FitOptions.create(per_curve=("scale",), normalise=True).fitted_names()


def test_one_definition_per_option():
    """Each option is one field: its default, domain or check, and doc; the docstring of
    `vmjax.fit` lists every one of them."""
    seen = set()
    groups = (ModelOptions, DataOptions, NoiseOptions, StartOptions, SolverOptions, ProfileOptions)
    for cls in groups:
        for f in dataclasses.fields(cls):
            assert f.name not in seen, f.name
            seen.add(f.name)
            assert f.metadata["doc"], f.name
            assert f.metadata["domain"] is not None or f.metadata["check"] is not None, f.name
            assert f"`{f.name}` (default" in vmjax.fit.__doc__, f.name
    assert seen >= set(FLAT) | set(NEW)


def test_signature_and_unknown_keywords():
    import inspect

    params = inspect.signature(vmjax.fit).parameters
    assert params["normalise"].default is False and params["n_starts"].default is None
    assert set(FLAT) <= set(params)
    with pytest.raises(TypeError, match="unexpected keyword argument 'normalize'"):
        FitOptions.create(normalize=True)  # a misspelt option is not ignored


def test_options_object_and_keywords_agree():
    base = FitOptions(data=DataOptions(normalise=True), starts=StartOptions(n_starts=3))
    opts = FitOptions.create(base, n_starts=5, t1=False)
    assert opts.data.normalise and opts.starts.n_starts == 5 and opts.simulate == dict(t1=False)
    assert base.starts.n_starts == 3  # immutable: create made a new one


BAD = [
    (dict(model="mean"), "model"),
    (dict(fit=("p0", "p0")), "fit"),
    (dict(fit=("foo",)), "fit"),
    (dict(fit=()), "fit"),
    (dict(fixed=dict(p0=float("nan"))), "fixed"),
    (dict(fixed=dict(bar=1.0)), "fixed"),
    (dict(bounds=dict(p0=(4.0, 3.0))), "bounds"),
    (dict(bounds=dict(p0=3.0)), "bounds"),
    (dict(time_unit="furlongs"), "time_unit"),
    (dict(t_offset="later"), "t_offset"),
    (dict(t_offset=float("inf")), "t_offset"),
    (dict(cell_area=0.0), "cell_area"),
    (dict(normalise="yes"), "normalise"),
    (dict(t_start=5.0, t_end=1.0), "t_end"),
    (dict(t_start=float("nan")), "t_start"),
    (dict(max_observations=0), "max_observations"),
    (dict(max_noise_ratio=0.5), "max_noise_ratio"),
    (dict(n_starts=0), "n_starts"),
    (dict(seed=-1), "seed"),
    (dict(rtol=2.0), "rtol"),
    (dict(max_iterations=0), "max_iterations"),
    (dict(rho=1.0), "rho"),
    (dict(n_cells=2), "n_cells"),
    (dict(dtype="float32"), "dtype"),
    (dict(save_ts=[1.0]), "save_ts"),
    (dict(tension="sine"), "tension"),
    (dict(compare=("ramp",)), "compare"),
    (dict(compare=("constant", "sine")), "compare"),
    (dict(noise="poisson"), "noise"),
    (dict(per_curve=("gamma",)), "per_curve"),
    (dict(start=dict(t_offset_a=1.0)), "start"),
    (dict(max_starts=0), "max_starts"),
    (dict(profile=("foo",)), "profile"),
    (dict(profile_points=2), "profile_points"),
]


@pytest.mark.parametrize("keywords, name", BAD, ids=[f"{k}" for k, _ in BAD])
def test_bad_options_are_refused(keywords, name):
    with pytest.raises(vmjax.ArgumentError) as e:
        FitOptions.create(**keywords)
    assert e.value.argument == name


def test_inconsistent_parameters_are_refused():
    with pytest.raises(vmjax.ArgumentError, match="mean field only"):
        FitOptions.create(fit=("phi_w",)).fitted_names()
    with pytest.raises(vmjax.ArgumentError, match="not a parameter of the mean field"):
        FitOptions.create(model="meanfield", fit=("k",)).fitted_names()
    with pytest.raises(vmjax.ArgumentError, match="only their ratio"):
        FitOptions.create(model="meanfield", fit=("phi_w",), time_unit="s").fitted_names()


def test_the_docs_table_is_current():
    """`docs/inference.md` lists every option from its definition (regenerate the block with
    `vmjax.inference._options.options_markdown()`)."""
    import pathlib
    import re

    from vmjax.inference._options import options_markdown

    doc = (pathlib.Path(__file__).parents[2] / "docs" / "inference.md").read_text()
    start = "<!-- generated: fit options (vmjax.inference._options.options_markdown) -->\n"
    (block,) = re.findall(re.escape(start) + r"(.*?)<!-- end generated -->", doc, flags=re.S)
    assert block == options_markdown()
