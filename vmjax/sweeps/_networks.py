"""The networks of a run or a sweep: how they are made, once, for the API, the CLI and `reproduce`.

A `NetworkSpec` says how to make the networks (generator and sizes, or a file; the wound; an
optional relaxation of the intact tissue before wounding) and is the one record of their
provenance (`sweep.json`'s `provenance`, `result.json`'s `protocol`). `build_networks` makes them.
"""

from __future__ import annotations

import dataclasses
import os
import warnings

from .._domains import DOMAINS, ArgumentError, check
from .._results import SimulationError
from ..dynamics import relax
from ..mesh import Tissue, hexagonal_tissue, load_tissue, make_wound, voronoi_tissue
from ..physics import Params
from ._grid import NamedTissue

#: Each field's argument in `vmjax._domains.DOMAINS` (its domain, default and doc).
DOMAIN_OF = dict(
    rows="rows",
    cols="cols",
    n_cells="n_cells",
    n_networks="n_networks",
    seed="seed",
    lloyd="lloyd_iterations",
    preferred_area="preferred_area",
    periodic="periodic",
    wound_cells="wound_cells",
    relax_time="t_relax",
)

#: The generated kinds of network (anything else is the path of a network file).
GENERATED = ("hex", "voronoi")


@dataclasses.dataclass(frozen=True)
class NetworkSpec:
    """How the networks are made (and the record of it).

    **Fields:** `network` (`"hex"`, `"voronoi"` or the path of a network file written by
    `Tissue.save`), `rows` / `cols` (hexagonal), `n_cells`, `n_networks`, `seed` (the first
    network's; the next ones take `seed + 1, ...`), `lloyd` and `preferred_area` (Voronoi),
    `periodic` (a generated network in a periodic box instead of a fixed outer ring,
    `docs/periodic.md`; a network file has its own boundary), `wound_cells` (N_W cells removed
    at the centre; 0: none, or the file's own wound) and `relax_time` (tau_mu of relaxation of
    the intact tissue before wounding, as the reference protocol does; 0: none). The defaults
    are the paper's hexagonal network with a one-cell wound.
    """

    network: str = "hex"
    rows: int = DOMAINS["rows"].default
    cols: int = DOMAINS["cols"].default
    n_cells: int = DOMAINS["n_cells"].default
    n_networks: int = DOMAINS["n_networks"].default
    seed: int = DOMAINS["seed"].default
    lloyd: int = DOMAINS["lloyd_iterations"].default
    preferred_area: str = DOMAINS["preferred_area"].default
    periodic: bool = DOMAINS["periodic"].default
    wound_cells: int = DOMAINS["wound_cells"].default
    relax_time: float = DOMAINS["t_relax"].default

    def checked(self) -> NetworkSpec:
        """The spec with every size in its domain (`vmjax._domains.DOMAINS`).

        **Raises:** `vmjax.ArgumentError` naming the field's argument.
        """
        values = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            values[f.name] = (
                v if f.name == "network" else check(f.name, v, domain=DOMAIN_OF[f.name])
            )
        if not isinstance(self.network, str) or not self.network:
            raise ArgumentError("network", self.network, "must be 'hex', 'voronoi' or a file path")
        return NetworkSpec(**values)

    def as_dict(self) -> dict:
        """The JSON-able record (provenance); `periodic` only when set, so that a fixed ring's
        record is as before (and an earlier sweep resumes)."""
        out = dataclasses.asdict(self)
        if not out["periodic"]:
            del out["periodic"]
        return out

    @property
    def is_file(self) -> bool:
        return self.network not in GENERATED


def _base(spec: NetworkSpec) -> list[tuple[str, Tissue, int]]:
    """The unwounded (or file) networks, with their names and seeds."""
    if spec.network == "hex":
        return [("hex", hexagonal_tissue(spec.rows, spec.cols, periodic=spec.periodic), -1)]
    if spec.network == "voronoi":
        return [
            (
                f"voronoi-{seed}",
                voronoi_tissue(
                    spec.n_cells,
                    seed,
                    lloyd_iterations=spec.lloyd,
                    preferred_area=spec.preferred_area,
                    periodic=spec.periodic,
                ),
                seed,
            )
            for seed in range(spec.seed, spec.seed + spec.n_networks)
        ]
    path = spec.network
    if not (os.path.exists(path) or os.sep in path or path.endswith(".json")):
        raise ArgumentError(
            "network", path, "unknown network", "use 'hex', 'voronoi' or the path of a network file"
        )
    tissue = load_tissue(path)
    if spec.periodic and not tissue.is_periodic:
        raise ArgumentError(
            "periodic", True, "the network file has a fixed outer ring (a file has its own "
            "boundary)", "drop --periodic, or save a periodic network to the file",
        )  # fmt: skip
    return [(os.path.splitext(os.path.basename(path))[0], tissue, -1)]


def build_networks(
    spec: NetworkSpec,
    relax_params: Params | None = None,
    relax_options: dict | None = None,
    *,
    on_relax_failure: str = "raise",
) -> list[NamedTissue]:
    """Make the networks of `spec`: generate (or read), relax intact for `relax_time`, wound.

    **Arguments:**

    - `spec`: a `NetworkSpec`.
    - `relax_params`: the `vmjax.Params` of the relaxation (with lambda_W = 0: nothing is
      wounded yet); needed when `spec.relax_time > 0`.
    - `relax_options`: keyword arguments of `vmjax.relax` (the run's integrator, T1 setting,
      precision and fold rule).
    - `on_relax_failure`: `"raise"` (a `vmjax.SimulationError`) or `"record"`: the network is
      kept unrelaxed, with the failure in its `NamedTissue.failure` (a sweep then records its
      runs as failed and goes on with the others) and a warning.

    **Returns:** a list of `NamedTissue` (names `hex`, `voronoi-<seed>` or the file's stem).

    **Raises:** `vmjax.ArgumentError` for a network file that is already wounded while
    `wound_cells > 0` or `relax_time > 0` (the message names the flags that fix it), or a wound
    as large as the network; `vmjax.MalformedNetworkError` / `OSError` for a bad file.
    """
    spec = spec.checked()
    out = []
    for name, tissue, seed in _base(spec):
        if tissue.has_wound and (spec.wound_cells or spec.relax_time > 0):
            raise ArgumentError(
                "network",
                spec.network,
                "the network file already has a wound",
                "simulate it as it is with --wound-cells 0 and --relax-time 0 (and no "
                "--preset reference, which relaxes the intact tissue first), or give an intact "
                "network",
            )
        if spec.wound_cells >= tissue.n_cells:
            raise ArgumentError(
                "wound_cells", spec.wound_cells, f"the network has only {tissue.n_cells} cells"
            )
        failure = None
        if spec.relax_time > 0:
            if relax_params is None:
                raise ValueError("build_networks: relax_time > 0 needs relax_params")
            try:
                tissue = relax(tissue, relax_params, spec.relax_time, **(relax_options or {}))
            except SimulationError as e:
                if on_relax_failure == "raise":
                    raise
                failure = f"{name}: {e}"
                warnings.warn(f"{failure}; its runs are recorded as failed", stacklevel=2)
        if spec.wound_cells:
            tissue = make_wound(tissue, spec.wound_cells)
        out.append(NamedTissue(name, tissue, seed, failure=failure))
    return out
