"""The paper's studies: the networks, grids and printed laws that `reproduce` runs and compares.

Every value here is either the paper's (the printed fits, Eqs. 14, 16, 18 and 21; gamma; the
network sizes) or a resolution choice of vmjax's (`quick`, `full` and `preset` grids), said as
such in `docs/reproduce.md`. This is also the one table of the paper's setups: the presets of
`vmjax sweep --preset NAME` (`PRESETS`) are made from it.

This module imports only numpy (the command line reads `PRESETS` while it builds its parser).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal

import numpy as np

#: The paper's printed fits, read-only: threshold lines lambda_clo = A (B - p0) and the
#: closure-time law t = C (lambda_W - lambda_clo)^(-D) of the hexagonal N_W = 1 network.
PAPER = MappingProxyType(
    {
        "hex-nw1": MappingProxyType({"equation": "Eq. 14", "A": 1.265, "B": 3.338}),
        "hex-nw10": MappingProxyType({"equation": "Eq. 16", "A": 3.05, "B": 3.613}),
        "voronoi-nw1": MappingProxyType({"equation": "Eq. 18", "A": 2.26, "B": 3.345}),
        "closure-time": MappingProxyType({"equation": "Eq. 21", "C": 0.766, "D": 1.05}),
    }
)


def grid_values(start: float, stop: float, step: float) -> list[float]:
    """`start, start + step, ..., stop` (stop included): `vmjax._domains.grid_range`, the one
    range of grid axes."""
    from .._domains import grid_range

    return grid_range(start, stop, step)


@dataclass(frozen=True)
class Study:
    """One of the paper's (p0, lambda_W) diagrams, with T1s on and off.

    - `name`: the key of the study (and of its printed law in `PAPER`).
    - `title`: what the figures and the report call it.
    - `network`: "hex" (15 x 15 = 225 cells) or "voronoi" (225 cells, 5 Lloyd iterations).
    - `wound_cells`: N_W; `gamma`: the paper's gamma for this network.
    - `p0`, `lambda_w`: `(start, stop, step)` of each grid axis, per mode.
    - `n_networks`: Voronoi networks per mode (seeds 0, 1, ...).
    - `size`: rows (= columns) of the hexagonal network, cells of a Voronoi one (the paper's:
      15, 225).
    - `dt`: the sweep's Euler step (tau_mu). 0.01 resolves the N_W = 1 studies; the N_W = 10
      wound under lambda_W of 5-8 needs 0.002 (at 0.01 its closure flips with rounding and
      many closing wounds come out partial: `docs/reproduce.md`).
    - `relax_time`: relaxation of the intact tissue before wounding (tau_mu; 0: wounded as
      built, as the studies are).

    The modes of `p0`, `lambda_w` and `n_networks`: `quick` and `full` for `reproduce`, and
    `preset` for `vmjax sweep --preset NAME` (default: `full`).
    """

    name: str
    title: str
    network: Literal["hex", "voronoi"]
    wound_cells: int
    gamma: float
    p0: dict = field(default_factory=dict)
    lambda_w: dict = field(default_factory=dict)
    n_networks: dict = field(default_factory=lambda: {"quick": 1, "full": 1})
    size: int | None = None
    dt: float = 0.01
    relax_time: float = 0.0

    def _mode(self, table: dict, mode: str):
        return table[mode] if mode in table else table["full"]

    def grid(self, mode: str) -> dict:
        """The sweep grid of `mode`: gamma, p0, lambda_W, T1s on and off."""
        return dict(
            gamma=[self.gamma],
            p0=grid_values(*self._mode(self.p0, mode)),
            lambda_w=grid_values(*self._mode(self.lambda_w, mode)),
            t1=[True, False],
        )

    def n_runs(self, mode: str) -> int:
        g = self.grid(mode)
        return len(g["p0"]) * len(g["lambda_w"]) * 2 * self._mode(self.n_networks, mode)

    def network_settings(self, mode: str) -> dict:
        """The fields of this study's `vmjax.sweeps.NetworkSpec` in `mode`."""
        hex_n, n_cells = (self.size or 15, 225) if self.network == "hex" else (15, self.size or 225)
        return dict(
            network=self.network,
            rows=hex_n,
            cols=hex_n,
            n_cells=n_cells,
            n_networks=self._mode(self.n_networks, mode),
            seed=0,
            lloyd=5,
            preferred_area="mean",
            wound_cells=self.wound_cells,
            relax_time=self.relax_time,
        )

    def tissues(self, mode: str) -> list:
        """The wounded networks (`NamedTissue`s; Voronoi ones named `voronoi-<seed>`), made by
        `vmjax.sweeps.build_networks` from `network_settings`."""
        from ..physics import Params
        from ..sweeps import NetworkSpec, build_networks

        # A relaxation (if any) at the grid's median p0 without wound tension, with the sweep's
        # Euler step, as `vmjax sweep --relax-time` does.
        p0 = float(np.median(self.grid(mode)["p0"]))
        return build_networks(
            NetworkSpec(**self.network_settings(mode)),
            Params(gamma=self.gamma, p0=p0, lambda_w=0.0),
            dict(solver="euler", dt=self.dt, invalid_tissue="continue"),
            on_relax_failure="record",
        )

    def preset(self, t1: bool) -> dict:
        """The settings of `vmjax sweep --preset` for this study (grid axes as
        `START:STOP:STEP`)."""

        def axis(spec):
            return ":".join(f"{x:g}" for x in spec)

        return dict(
            self.network_settings("preset"),
            gamma=f"{self.gamma:g}",
            p0=axis(self._mode(self.p0, "preset")),
            lambda_w=axis(self._mode(self.lambda_w, "preset")),
            dt=self.dt,
            t1=t1,
        )

    def mean_field(self, tissues) -> dict:
        """Mean-field arguments of this study's networks (Eq. 10): N_W, and for irregular
        networks the mean cell ratio rho and the wound's ratio rho_W (averaged over the
        networks); the hexagonal network takes the regular hexagon's."""
        if self.network == "hex":
            return dict(n_wound=self.wound_cells)
        from ..theory import polygon_rho, tissue_rho

        rho, rho_w = [], []
        for nt in tissues:
            t = nt.tissue
            rho.append(float(tissue_rho(np.asarray(t.vertices), list(t.cells))))
            rho_w.append(float(polygon_rho(np.asarray(t.vertices)[np.asarray(t.wound)])))
        return dict(n_wound=self.wound_cells, rho=float(np.mean(rho)), rho_w=float(np.mean(rho_w)))


#: The studies of Figs. 4-6, in the order they run. `quick` takes coarser grids (and 3
#: Voronoi networks instead of 10); `full` is the paper's resolution.
STUDIES = (
    Study(
        "hex-nw1",
        "hexagonal, 225 cells, N_W = 1",
        "hex",
        1,
        1.429,
        p0={"quick": (2.90, 3.80, 0.06), "full": (2.90, 3.80, 0.03)},
        # The preset is the paper's Fig. 4a grid (496 runs), `vmjax sweep`'s default.
        lambda_w={"quick": (0.0, 1.5, 0.1), "full": (0.0, 1.5, 0.05), "preset": (0.0, 1.5, 0.1)},
    ),
    Study(
        "hex-nw10",
        "hexagonal, 225 cells, N_W = 10",
        "hex",
        10,
        1.429,
        p0={"quick": (2.90, 3.80, 0.1), "full": (2.90, 3.80, 0.03)},
        lambda_w={"quick": (0.0, 8.0, 0.5), "full": (0.0, 8.0, 0.2)},
        dt=0.002,
    ),
    Study(
        "voronoi-nw1",
        "Voronoi, 225 cells, N_W = 1",
        "voronoi",
        1,
        1.84,
        p0={"quick": (3.0, 3.8, 0.1), "full": (3.0, 3.8, 0.05)},
        lambda_w={"quick": (0.0, 1.5, 0.15), "full": (0.0, 1.5, 0.1)},
        n_networks={"quick": 3, "full": 10},
    ),
)


#: `vmjax sweep --preset NAME`: each study with T1s, and `NAME-no-t1` without.
PRESETS = {
    f"{st.name}{suffix}": st.preset(t1)
    for st in STUDIES
    for suffix, t1 in (("", True), ("-no-t1", False))
}
