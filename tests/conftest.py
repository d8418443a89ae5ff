import gc
import os

import jax
import pytest

# The commands the tests run in-process leave the user's persistent compilation cache alone;
# the tests of the cache itself run their command in a subprocess with VMJAX_CACHE=1.
os.environ["VMJAX_CACHE"] = "0"

# float64 and strict dtype / rank promotion in the tests, so that silent promotions
# and broadcasts in library code fail loudly here (users keep JAX's defaults).
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")


def _memory_mappings() -> int:
    """How many memory mappings this process holds (Linux; 0 where /proc is not there)."""
    try:
        with open("/proc/self/maps", "rb") as f:
            return sum(1 for _ in f)
    except OSError:
        return 0


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop the compiled programs after a test module once the process holds many memory
    mappings. Each XLA:CPU executable holds a few; a thousand tests' worth of them in one
    process passed the kernel's limit (`vm.max_map_count`, 65530) and the next compilation
    crashed with a segmentation fault. (Dropping them after every module costs the modules that
    share programs their recompilation: minutes over the suite.)"""
    yield
    if _memory_mappings() > 25_000:
        jax.clear_caches()
        gc.collect()
