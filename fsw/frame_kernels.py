"""booster.frames' pure functions, compiled once for the FSW's kernels: a kernel calls these, not its own alias
of the same function (each alias would be compiled, and exported, again)."""

from __future__ import annotations

from booster.frames import quat_from_rotation_vector, quat_multiply, rotation_matrix
from booster.jit import kernel

rotation_matrix_kernel = kernel(rotation_matrix)
quat_multiply_kernel = kernel(quat_multiply)
quat_from_rotation_vector_kernel = kernel(quat_from_rotation_vector)
