"""jaxtyping aliases shared by the JAX kernels (checked at run time in the tests)."""

from jaxtyping import Array, Float

Scalar = Float[Array, ""]
BodyVector = Float[Array, "nbody 6"]
DofVector = Float[Array, " ndof"]
DofMatrix = Float[Array, "ndof ndof"]
Point = Float[Array, "3"]
