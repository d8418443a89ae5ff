import jax

# float64 and strict dtype / rank promotion in the tests, so that silent promotions
# and broadcasts in library code fail loudly here (users keep JAX's defaults).
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")
