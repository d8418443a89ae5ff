"""The paper's studies: the networks, grids and printed laws that `reproduce` runs and compares.

Every value here is either the paper's (the printed fits, Eqs. 14, 16, 18 and 21; gamma; the
network sizes) or a resolution choice of vmjax's (`quick` and `full` grids), said as such in
`docs/reproduce.md`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal

import numpy as np

__all__ = ["PAPER", "STUDIES", "Study", "grid_values"]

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
    """`start, start + step, ..., stop` (stop included), rounded to 10 decimals."""
    n = int(round((stop - start) / step)) + 1
    return [round(start + i * step, 10) for i in range(n)]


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

    def grid(self, mode: str) -> dict:
        """The sweep grid of `mode`: gamma, p0, lambda_W, T1s on and off."""
        return dict(
            gamma=[self.gamma],
            p0=grid_values(*self.p0[mode]),
            lambda_w=grid_values(*self.lambda_w[mode]),
            t1=[True, False],
        )

    def n_runs(self, mode: str) -> int:
        g = self.grid(mode)
        return len(g["p0"]) * len(g["lambda_w"]) * 2 * self.n_networks[mode]

    def tissues(self, mode: str) -> list:
        """The wounded networks (`NamedTissue`s; Voronoi ones named `voronoi-<seed>`)."""
        import vmjax

        if self.network == "hex":
            n = self.size or 15
            t = vmjax.make_wound(vmjax.hexagonal_tissue(n, n), self.wound_cells)
            return [vmjax.NamedTissue("hex", t)]
        return [
            vmjax.NamedTissue(
                f"voronoi-{seed}",
                vmjax.make_wound(vmjax.voronoi_tissue(self.size or 225, seed), self.wound_cells),
                seed,
            )
            for seed in range(self.n_networks[mode])
        ]

    def mean_field(self, tissues) -> dict:
        """Mean-field arguments of this study's networks (Eq. 10): N_W, and for irregular
        networks the mean cell ratio rho and the wound's ratio rho_W (averaged over the
        networks); the hexagonal network takes the regular hexagon's."""
        if self.network == "hex":
            return dict(n_wound=self.wound_cells)
        import vmjax.theory as T

        rho, rho_w = [], []
        for nt in tissues:
            t = nt.tissue
            rho.append(float(T.tissue_rho(np.asarray(t.vertices), list(t.cells))))
            rho_w.append(float(T.polygon_rho(np.asarray(t.vertices)[np.asarray(t.wound)])))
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
        lambda_w={"quick": (0.0, 1.5, 0.1), "full": (0.0, 1.5, 0.05)},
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
