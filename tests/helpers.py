"""Shared test helpers: tree comparison, finite differences and small canned networks."""

import jax
import numpy as np

import vmjax


def tree_allclose(a, b, rtol=1e-8, atol=1e-10):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    if len(la) != len(lb):
        return False
    return all(
        np.allclose(np.asarray(x), np.asarray(y), rtol=rtol, atol=atol) for x, y in zip(la, lb)
    )


def central_difference(f, x, eps=1e-6):
    """Central finite-difference gradient of scalar `f` at array `x` (numpy, float64)."""
    x = np.array(x, dtype=np.float64)
    g = np.zeros_like(x)
    it = np.nditer(x, flags=["multi_index"])
    for _ in it:
        i = it.multi_index
        xp, xm = x.copy(), x.copy()
        xp[i] += eps
        xm[i] -= eps
        g[i] = (float(f(xp)) - float(f(xm))) / (2 * eps)
    return g


def perturbed(tissue, scale=0.02, seed=0):
    """The tissue with its mobile vertices displaced by uniform noise of amplitude `scale`."""
    rng = np.random.default_rng(seed)
    x = (
        tissue.vertices
        + scale * rng.uniform(-1, 1, tissue.vertices.shape) * (~tissue.fixed)[:, None]
    )
    return tissue.with_vertices(x)


def small_hex(rows=5, cols=5, wound=1):
    t = vmjax.hexagonal_tissue(rows, cols)
    return vmjax.make_wound(t, wound) if wound else t


def numpy_energy(x, tissue, gamma, p0, lambda_w, k=1.0):
    """Independent plain-numpy evaluation of Eq. 3 (per-cell A0 normalisation)."""
    x = np.asarray(x)
    F = 0.0
    gamma = np.broadcast_to(gamma, (tissue.n_cells,))
    p0 = np.broadcast_to(p0, (tissue.n_cells,))
    k = np.broadcast_to(k, (tissue.n_cells,))
    for c, cell in enumerate(tissue.cells):
        xy = x[list(cell)]
        nxt = np.roll(xy, -1, axis=0)
        A = 0.5 * np.sum(xy[:, 0] * nxt[:, 1] - nxt[:, 0] * xy[:, 1])
        P = np.sum(np.linalg.norm(nxt - xy, axis=1))
        a = A / tissue.A0[c]
        p = P / np.sqrt(tissue.A0[c])
        F += 0.5 * k[c] * (a - 1) ** 2 + 0.5 * gamma[c] * (p - p0[c]) ** 2
    if tissue.wound:
        xy = x[list(tissue.wound)]
        PW = np.sum(np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1))
        F += lambda_w * PW / np.sqrt(np.mean(tissue.A0))
    return F


def assert_one_line_error(capsys, argv, *needles) -> str:
    """Run the command line on `argv`: exit status 2, exactly one line on stderr, starting
    "vmjax: error:" and holding every one of `needles`. **Returns:** that line."""
    from vmjax.cli import main

    rc = main(argv)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, (argv, err)
    assert len(lines) == 1, err
    assert lines[0].startswith("vmjax: error:"), err
    for text in needles:
        assert text in lines[0], (text, lines[0])
    return lines[0]
