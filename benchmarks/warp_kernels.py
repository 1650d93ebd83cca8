"""NVIDIA Warp kernels for the spring scenes (float64), imported only when ``warp`` is installed.

Two launches per step on ``device="cpu"``: one thread per spring adds the Hooke forces with atomic
adds, then one thread per particle adds its weight, takes the semi-implicit Euler step and clears
its force for the next step. Units: m, m/s, kg, N, s.
"""

from __future__ import annotations

import warp as wp

wp.config.log_level = wp.LOG_WARNING  # no greeting on init


@wp.kernel
def spring_forces(
    position: wp.array(dtype=wp.vec3d),  # type: ignore[valid-type]
    end_a: wp.array(dtype=wp.int32),  # type: ignore[valid-type]
    end_b: wp.array(dtype=wp.int32),  # type: ignore[valid-type]
    stiffness: wp.array(dtype=wp.float64),  # type: ignore[valid-type]
    rest_length: wp.array(dtype=wp.float64),  # type: ignore[valid-type]
    force: wp.array(dtype=wp.vec3d),  # type: ignore[valid-type]
) -> None:
    """f_a = -k (L - l) d / L, f_b = -f_a, d = p_a - p_b; nothing at L = 0."""
    s = wp.tid()
    i = end_a[s]
    j = end_b[s]
    d = position[i] - position[j]
    length = wp.length(d)
    if length == wp.float64(0.0):
        return
    scale = -stiffness[s] * (length - rest_length[s]) / length
    f = d * scale
    wp.atomic_add(force, i, f)
    wp.atomic_sub(force, j, f)


@wp.kernel
def integrate(
    position: wp.array(dtype=wp.vec3d),  # type: ignore[valid-type]
    velocity: wp.array(dtype=wp.vec3d),  # type: ignore[valid-type]
    force: wp.array(dtype=wp.vec3d),  # type: ignore[valid-type]
    weight: wp.array(dtype=wp.vec3d),  # type: ignore[valid-type]
    inverse_mass: wp.array(dtype=wp.float64),  # type: ignore[valid-type]
    dt: wp.float64,
) -> None:
    """f += m g; v += (f / m) dt; p += v dt; then zero f for the next step."""
    i = wp.tid()
    f = force[i] + weight[i]
    v = velocity[i] + f * (inverse_mass[i] * dt)
    velocity[i] = v
    position[i] = position[i] + v * dt
    force[i] = wp.vec3d()
