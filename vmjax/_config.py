"""Numerical precision: vmjax is a physics code and works in float64 by default."""

import jax

# Without this JAX silently truncates to float32. Enabled once, on import of vmjax, so that users
# never have to set a JAX flag; float32 stays selectable per run (`simulate(..., dtype=...)`).
jax.config.update("jax_enable_x64", True)
