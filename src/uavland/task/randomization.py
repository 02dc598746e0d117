"""Domain randomisation of the landing task: the vehicle, the sensors and the wind, per episode.

A policy trained on one simulator meets a slightly different vehicle on another (or on a real
drone). Training on a family of vehicles instead of one (Tobin et al. 2017, "Domain
Randomization for Transferring Deep Neural Networks from Simulation to the Real World"; Peng et
al. 2018 for dynamics) makes it robust to that difference. ``Randomization`` holds the ranges;
every range is zero by default, which is off: the task and its results are then exactly the
nominal ones.

What is drawn, and when:

- at reset, from the episode's key: the vehicle (``IrisParams``: mass with the inertia scaled
  alike, motor constant, both motor time constants, rotor drag coefficient), a steady horizontal
  wind force, and the gust's first value;
- at every agent step: Gaussian noise on the observation the agent sees (the task's reward and
  touchdown use the true state), and the gust, a first-order Gauss-Markov process (the
  discrete Dryden form) held as an external force on the body for the step.

The flight controller flies the episode's vehicle with PX4's hover-thrust estimate converged
(``IrisParams.hover_thrust``, as the nominal flights do), so mass and motor-constant changes act
through the attitude and rate loops (torque per command, inertia), the motor lag and the drag,
not through a constant altitude error that PX4 itself would estimate away within seconds.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from uavland.struct import pytree_dataclass, replace
from uavland.task import landing
from uavland.vehicle.iris import IrisParams

#: Fields that scale a vehicle fact by a factor drawn uniformly from [1 - r, 1 + r].
RELATIVE_FIELDS = ("mass", "motor_constant", "motor_time_constant", "rotor_drag")


@dataclass(frozen=True)
class Randomization:
    """Ranges of the per-episode randomisation; all zero (the default) is off.

    Relative ranges ``r`` scale a fact by ``U(1 - r, 1 + r)`` and must lie in [0, 1)."""

    #: Mass and the three moments of inertia (a heavier iris of the same shape), relative.
    mass: float = 0.0
    #: Thrust per squared rotor speed (``IrisParams.motor_constant``), relative.
    motor_constant: float = 0.0
    #: Both motor time constants (up and down) by the same factor, relative.
    motor_time_constant: float = 0.0
    #: Rotor drag coefficient, relative.
    rotor_drag: float = 0.0
    #: Standard deviation of the noise on the observed position, m (per component, per step).
    position_noise: float = 0.0
    #: Standard deviation of the noise on the observed velocity, m/s.
    velocity_noise: float = 0.0
    #: Largest steady horizontal wind force, N: magnitude U(0, wind_force), direction uniform.
    wind_force: float = 0.0
    #: Standard deviation of each horizontal component of the gust force, N.
    gust_force: float = 0.0
    #: Correlation time of the gusts, s.
    gust_time: float = 1.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"randomization {f.name} must be a finite number >= 0, got {value!r}")
        for name in RELATIVE_FIELDS:
            if getattr(self, name) >= 1.0:
                raise ValueError(
                    f"randomization {name} is a relative half-range and must lie in [0, 1), "
                    f"got {getattr(self, name)!r}"
                )
        if self.gust_time <= 0:
            raise ValueError(f"randomization gust_time must be > 0 s, got {self.gust_time!r}")

    @property
    def vehicle(self) -> bool:
        return any(getattr(self, name) > 0 for name in RELATIVE_FIELDS)

    @property
    def noise(self) -> bool:
        return self.position_noise > 0 or self.velocity_noise > 0

    @property
    def wind(self) -> bool:
        return self.wind_force > 0 or self.gust_force > 0

    @property
    def enabled(self) -> bool:
        return self.vehicle or self.noise or self.wind


#: Off: the nominal task.
OFF = Randomization()

#: The documented robust-training ranges (docs/mujoco.md, "Transfer"): +-20 % mass and inertia,
#: +-15 % motor constant, +-30 % motor lag, +-50 % rotor drag, 2 cm / 5 cm/s sensor noise (a
#: PX4 EKF2 estimate with GPS/vision fusion is of that order), up to 1.5 N of steady wind (about
#: a tenth of the weight: a 5-6 m/s breeze on the iris' frontal area) and 0.5 N gusts.
ROBUST = Randomization(
    mass=0.2, motor_constant=0.15, motor_time_constant=0.3, rotor_drag=0.5,
    position_noise=0.02, velocity_noise=0.05, wind_force=1.5, gust_force=0.5, gust_time=1.0,
)  # fmt: skip

#: Test conditions beyond the training ranges (docs/mujoco.md, "Transfer"): 1.5x ROBUST's vehicle
#: ranges (+-30 % mass, ...), 2.5x its sensor noise, twice its wind and gusts. Not for training.
HARSH = Randomization(
    mass=0.3, motor_constant=0.225, motor_time_constant=0.45, rotor_drag=0.75,
    position_noise=0.05, velocity_noise=0.125, wind_force=3.0, gust_force=1.0, gust_time=1.0,
)  # fmt: skip

PRESETS = {"off": OFF, "robust": ROBUST, "harsh": HARSH}


def from_options(value: Randomization | dict | str | None) -> Randomization:
    """A ``Randomization`` from itself, a dict of its fields, a preset name, or None (off)."""
    if value is None:
        return OFF
    if isinstance(value, Randomization):
        return value
    if isinstance(value, str):
        if value not in PRESETS:
            raise ValueError(f"unknown randomization preset {value!r}; valid: {sorted(PRESETS)}")
        return PRESETS[value]
    if isinstance(value, dict):
        valid = {f.name for f in dataclasses.fields(Randomization)}
        wrong = sorted(set(value) - valid)
        if wrong:
            raise KeyError(f"unknown randomization key(s) {wrong}; valid keys: {sorted(valid)}")
        return Randomization(**value)
    raise TypeError(f"randomization must be a Randomization, dict, preset name or None, got {value!r}")


@pytree_dataclass
class EpisodeConditions:
    """What one episode drew: its vehicle, its wind, and the key its per-step draws come from."""

    iris: IrisParams
    wind: jnp.ndarray  # (3,) N, world frame, steady
    gust: jnp.ndarray  # (3,) N, world frame, this step's gust
    key: jax.Array


def _scale(key: jax.Array, half_range: float) -> jnp.ndarray:
    return jax.random.uniform(key, (), minval=1.0 - half_range, maxval=1.0 + half_range)


def sample_vehicle(r: Randomization, iris: IrisParams, key: jax.Array) -> IrisParams:
    """The episode's vehicle: ``iris`` with its facts scaled within the ranges of ``r``."""
    k_mass, k_motor, k_lag, k_drag = jax.random.split(key, 4)
    mass = _scale(k_mass, r.mass)
    lag = _scale(k_lag, r.motor_time_constant)
    return replace(
        iris,
        mass=iris.mass * mass,
        inertia=tuple(i * mass for i in iris.inertia),
        motor_constant=iris.motor_constant * _scale(k_motor, r.motor_constant),
        time_constant_up=iris.time_constant_up * lag,
        time_constant_down=iris.time_constant_down * lag,
        rotor_drag_coefficient=iris.rotor_drag_coefficient * _scale(k_drag, r.rotor_drag),
    )


def _horizontal(v: jnp.ndarray) -> jnp.ndarray:
    return jnp.concatenate([v, jnp.zeros(1, jnp.float32)])


def sample_episode(r: Randomization, iris: IrisParams, key: jax.Array) -> EpisodeConditions:
    """Draw an episode's conditions (the vehicle only where ``r.vehicle``, so that an unrandomised
    vehicle keeps its exact nominal facts)."""
    k_vehicle, k_wind, k_direction, k_gust, k_steps = jax.random.split(key, 5)
    if r.vehicle:
        iris = sample_vehicle(r, iris, k_vehicle)
    angle = jax.random.uniform(k_direction, (), minval=-jnp.pi, maxval=jnp.pi)
    magnitude = jax.random.uniform(k_wind, (), maxval=r.wind_force)
    wind = _horizontal(magnitude * jnp.stack([jnp.cos(angle), jnp.sin(angle)]))
    gust = _horizontal(r.gust_force * jax.random.normal(k_gust, (2,)))
    return EpisodeConditions(iris, wind.astype(jnp.float32), gust.astype(jnp.float32), k_steps)


def external_force(conditions: EpisodeConditions) -> jnp.ndarray:
    """The wind's force on the body for this step (world frame, N)."""
    return conditions.wind + conditions.gust


def advance(
    r: Randomization, conditions: EpisodeConditions, dt: float
) -> tuple[EpisodeConditions, jnp.ndarray]:
    """One agent step of per-step draws: the next gust, and the observation noise (6,)."""
    key, k_gust, k_noise = jax.random.split(conditions.key, 3)
    keep = math.exp(-dt / r.gust_time)
    fresh = _horizontal(r.gust_force * jax.random.normal(k_gust, (2,)))
    gust = keep * conditions.gust + math.sqrt(1.0 - keep**2) * fresh
    scale = jnp.array([r.position_noise] * 3 + [r.velocity_noise] * 3, jnp.float32)
    noise = scale * jax.random.normal(k_noise, (landing.OBSERVATION_SIZE,))
    return replace(conditions, gust=gust.astype(jnp.float32), key=key), noise
