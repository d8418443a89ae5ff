"""Helpers shared across the stage packages: the safe norm, atomic file writes, versions, bars.

Package-internal (not re-exported by `vmjax`); each has one implementation here, used by every
stage that needs it.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "safe_norm",
    "safe_sqrt",
    "atomic_json",
    "atomic_write_bytes",
    "json_default",
    "versions",
    "progress_bar",
    "moved_to_internal",
]


def moved_to_internal(package: str, name: str):
    """A stage package's `__getattr__`: `name`, moved to `<package>.internal`, with a
    `DeprecationWarning` (its internals were once exported with the public names); otherwise
    the usual `AttributeError`."""
    import importlib
    import warnings

    if not name.startswith("__"):
        internal = importlib.import_module(package + ".internal")
        if name in vars(internal):
            warnings.warn(
                f"{package}.{name} is internal and has moved to {package}.internal.{name}; "
                "its name and signature may change without notice",
                DeprecationWarning,
                stacklevel=2,
            )
            return getattr(internal, name)
    raise AttributeError(f"module {package!r} has no attribute {name!r}")


def safe_sqrt(d2, xp=None):
    """`sqrt(d2)` with a finite (zero) gradient at `d2 = 0`.

    The double `where` keeps the NaN of `d/|d|` at zero out of both branches of the gradient
    (as in `jax_md.space.distance` and `jax_md.util.safe_mask`): a zero-length edge, which
    occurs right at a T1, gives finite forces. `xp` is `numpy` or `jax.numpy` (default: JAX).
    """
    if xp is None:
        import jax.numpy as xp
    ok = d2 > 0
    return xp.where(ok, xp.sqrt(xp.where(ok, d2, 1.0)), 0.0)


def safe_norm(d, axis: int = -1, xp=None):
    """Euclidean norm of `d` along `axis`, with a finite (zero) gradient at zero length."""
    if xp is None:
        import jax.numpy as xp
    return safe_sqrt(xp.sum(d * d, axis=axis), xp)


def json_default(o):
    """`json.dump` fallback for numpy scalars and arrays."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON-able: {type(o).__name__}")


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> str:
    """Write `data` to `path` through a temporary file renamed into place (fsynced), so that an
    interrupted write never leaves a truncated file. **Returns:** the path as a string."""
    path = os.fspath(path)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def atomic_json(
    path: str | os.PathLike, obj: Any, indent: int | None = 2, newline: bool = True
) -> str:
    """Write `obj` as JSON to `path` atomically (see `atomic_write_bytes`); numpy values are
    converted. **Returns:** the path as a string."""
    text = json.dumps(obj, indent=indent, default=json_default)
    if newline:
        text += "\n"
    return atomic_write_bytes(Path(path), text.encode())


def versions() -> dict[str, str]:
    """Versions of vmjax, its numerical dependencies, Python and the platform (for provenance)."""
    import diffrax
    import equinox
    import jax
    import jaxlib
    import optimistix

    from . import __version__

    return dict(
        vmjax=__version__,
        jax=jax.__version__,
        jaxlib=jaxlib.__version__,
        diffrax=diffrax.__version__,
        equinox=equinox.__version__,
        optimistix=optimistix.__version__,
        numpy=np.__version__,
        python=platform.python_version(),
        platform=platform.platform(),
    )


class _NoBar:
    def update(self, n=1):
        pass

    def set_postfix(self, *a, **k):
        pass

    def close(self):
        pass


def progress_bar(enabled: bool, **kwargs):
    """A `tqdm` bar with `kwargs` (total, unit, desc, ...), or a no-op stand-in when disabled.

    The bar is drawn only when stderr is a terminal (tqdm's `disable=None`): a log redirected
    to a file gets no carriage-return frames. `VMJAX_PROGRESS=1` draws it anyway.
    """
    if not enabled:
        return _NoBar()
    from tqdm.auto import tqdm

    force = os.environ.get("VMJAX_PROGRESS", "") == "1"
    return tqdm(disable=False if force else None, **kwargs)
