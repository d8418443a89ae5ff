"""Array type aliases used in signatures (jaxtyping)."""

from jaxtyping import Array, ArrayLike, Bool, Float, Int

Vertices = Float[Array, "V 2"]
VerticesLike = Float[ArrayLike, "V 2"]
Scalar = Float[Array, ""]
ScalarLike = Float[ArrayLike, ""]
PerCell = Float[ArrayLike, "*C"]
EdgeIndex = Int[Array, "E 2"]
FaceIndex = Int[Array, " E"]
Mask = Bool[Array, " N"]

__all__ = [
    "Array",
    "ArrayLike",
    "Vertices",
    "VerticesLike",
    "Scalar",
    "ScalarLike",
    "PerCell",
    "EdgeIndex",
    "FaceIndex",
    "Mask",
]
