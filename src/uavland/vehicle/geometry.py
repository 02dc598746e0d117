"""Small-vector algebra and unit quaternions (w, x, y, z) rotating body vectors into the world.

Written with explicit components, never ``jnp.sum``/``jnp.linalg.norm`` over a 3- or 4-vector:
under ``jax.vmap`` those become XLA reductions that break operator fusion, and the batched
simulator's inner loop ran 4x slower with them (benchmarks/env_throughput.py)."""

from __future__ import annotations

import jax.numpy as jnp


def dot(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    out = a[..., 0] * b[..., 0]
    for i in range(1, a.shape[-1]):
        out = out + a[..., i] * b[..., i]
    return out


def norm(a: jnp.ndarray) -> jnp.ndarray:
    return jnp.sqrt(dot(a, a))


def total(rows: jnp.ndarray) -> jnp.ndarray:
    """Sum over the first axis, unrolled (e.g. the four rotors' forces)."""
    out = rows[0]
    for i in range(1, rows.shape[0]):
        out = out + rows[i]
    return out


def identity() -> jnp.ndarray:
    return jnp.array([1.0, 0.0, 0.0, 0.0], dtype=jnp.float32)


def multiply(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """Hamilton product a * b."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return jnp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def conjugate(q: jnp.ndarray) -> jnp.ndarray:
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)


def rotate(q: jnp.ndarray, v: jnp.ndarray) -> jnp.ndarray:
    """Body vector v in the world frame: v + 2w(u x v) + 2u x (u x v), u = q's vector part.

    Written elementwise (no matrix product) so that XLA fuses it in batched loops."""
    u = q[1:]
    t = 2.0 * jnp.cross(u, v)
    return v + q[0] * t + jnp.cross(u, t)


def rotate_inverse(q: jnp.ndarray, v: jnp.ndarray) -> jnp.ndarray:
    """World vector v in the body frame."""
    return rotate(conjugate(q), v)


def from_matrix(r: jnp.ndarray) -> jnp.ndarray:
    """Quaternion (w >= 0) of a rotation matrix that turns by less than 180 degrees.

    Uses the trace branch only (branch-free for jit and vmap); exact for every rotation with
    trace > -1, which holds for the controller's attitude setpoints (tilt <= 45 deg, yaw 0)."""
    w = 0.5 * jnp.sqrt(jnp.maximum(1.0 + r[0, 0] + r[1, 1] + r[2, 2], 1e-12))
    inv = 0.25 / w
    return jnp.stack([w, (r[2, 1] - r[1, 2]) * inv, (r[0, 2] - r[2, 0]) * inv, (r[1, 0] - r[0, 1]) * inv])


def integrate(q: jnp.ndarray, body_rates: jnp.ndarray, dt: float) -> jnp.ndarray:
    """Rotate q by the body rates held for dt: q + dt/2 q*(0, w), renormalised.

    Second-order accurate in the turn angle per step (under 0.02 rad at 4 ms and the rate
    limits), and cheaper than the exponential map in the batched inner loop."""
    omega = jnp.concatenate([jnp.zeros_like(body_rates[:1]), body_rates])
    out = q + 0.5 * dt * multiply(q, omega)
    return out / norm(out)


def tilt(q: jnp.ndarray) -> jnp.ndarray:
    """Angle between the body z axis and the world vertical, rad."""
    return jnp.arccos(jnp.clip(1 - 2 * (q[1] * q[1] + q[2] * q[2]), -1.0, 1.0))


def yaw(q: jnp.ndarray) -> jnp.ndarray:
    return jnp.arctan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] * q[2] + q[3] * q[3]))
