"""The PX4 multicopter flight-controller cascade for velocity setpoints, with PX4's defaults.

    position -> velocity PID -> acceleration -> thrust vector (tilt limit) -> attitude setpoint
             -> attitude P -> body-rate PID -> mixer -> per-rotor thrust commands

Each stage is a function named after it, following PX4-Autopilot's ``PositionControl.cpp``
(mc_pos_control), ``AttitudeControl.cpp`` (mc_att_control), ``RateControl.cpp``
(mc_rate_control) and ``ControlAllocationPseudoInverse.cpp`` (control_allocator). PX4 works in
NED/FRD; we work in ENU/FLU, so signs of z are flipped but the laws are the same.

Differences from PX4, on purpose and small: every stage runs at the physics rate (PX4 runs
position control at the estimator rate, ~50-100 Hz in SITL); the derivative terms use the exact
finite difference of the state instead of PX4's low-pass-filtered estimates; the attitude
controller uses the plain quaternion error (PX4 additionally de-weights yaw with MC_YAW_WEIGHT,
which only matters for large yaw errors, and yaw is always held at 0 here); the rate integrators
are not frozen on the allocator's saturation flags (PX4's ``control_allocator_status`` feedback;
with the desaturation below the motors saturate only in the hardest manoeuvres of this task).
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from uavland.struct import pytree_dataclass
from uavland.vehicle import geometry
from uavland.vehicle.geometry import Vec3
from uavland.vehicle.iris import IrisParams

#: PX4Params' rotor geometry: static fields, compile-time constants (see PX4Params).
_ROTOR_GEOMETRY = ("ca_rotor_px", "ca_rotor_py", "ca_rotor_km")


@pytree_dataclass(static=_ROTOR_GEOMETRY)
class PX4Params:
    """PX4-Autopilot default parameters (PX4 parameter name in capitals beside each field).

    The rotor geometry (``ca_rotor_*``) is static, a compile-time constant as on PX4 (the
    allocation matrix is computed once from the airframe): ``mixer_matrix`` then folds into every
    compiled step instead of being recomputed from traced values."""

    xy_vel_p: float = 1.8  # MPC_XY_VEL_P_ACC, (m/s^2) / (m/s)
    xy_vel_i: float = 0.4  # MPC_XY_VEL_I_ACC
    xy_vel_d: float = 0.2  # MPC_XY_VEL_D_ACC
    z_vel_p: float = 4.0  # MPC_Z_VEL_P_ACC
    z_vel_i: float = 2.0  # MPC_Z_VEL_I_ACC
    z_vel_d: float = 0.0  # MPC_Z_VEL_D_ACC
    xy_pos_p: float = 0.95  # MPC_XY_P, (m/s) / m
    z_pos_p: float = 1.0  # MPC_Z_P
    tilt_max: float = math.radians(45.0)  # MPC_TILTMAX_AIR
    thrust_min: float = 0.12  # MPC_THR_MIN
    thrust_max: float = 1.0  # MPC_THR_MAX
    thrust_xy_margin: float = 0.3  # MPC_THR_XY_MARG
    xy_vel_max: float = 12.0  # MPC_XY_VEL_MAX, m/s
    z_vel_max_up: float = 3.0  # MPC_Z_VEL_MAX_UP
    z_vel_max_down: float = 1.5  # MPC_Z_VEL_MAX_DN
    attitude_p: tuple[float, float, float] = (6.5, 6.5, 2.8)  # MC_ROLL_P, MC_PITCH_P, MC_YAW_P
    rate_p: tuple[float, float, float] = (0.15, 0.15, 0.2)  # MC_ROLLRATE_P, MC_PITCHRATE_P, MC_YAWRATE_P
    rate_i: tuple[float, float, float] = (0.2, 0.2, 0.1)  # MC_ROLLRATE_I, MC_PITCHRATE_I, MC_YAWRATE_I
    rate_d: tuple[float, float, float] = (0.003, 0.003, 0.0)  # MC_ROLLRATE_D, MC_PITCHRATE_D, MC_YAWRATE_D
    rate_int_lim: tuple[float, float, float] = (0.3, 0.3, 0.3)  # MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM
    rate_max: tuple[float, float, float] = (
        math.radians(220.0),  # MC_ROLLRATE_MAX
        math.radians(220.0),  # MC_PITCHRATE_MAX
        math.radians(200.0),  # MC_YAWRATE_MAX
    )
    # The geometry control allocation assumes: PX4-Autopilot's SITL airframe
    # ROMFS/px4fmu_common/init.d-posix/airframes/10015_gazebo-classic_iris, in PX4's FRD body
    # frame (y right). It differs from the SDF's hub positions (vehicle/iris.py); SITL flies with it.
    ca_rotor_px: tuple[float, float, float, float] = (0.1515, -0.1515, 0.1515, -0.1515)  # CA_ROTOR0..3_PX, m
    ca_rotor_py: tuple[float, float, float, float] = (0.245, -0.1875, -0.245, 0.1875)  # CA_ROTOR0..3_PY, m
    ca_rotor_km: tuple[float, float, float, float] = (0.05, 0.05, -0.05, -0.05)  # CA_ROTOR0..3_KM (+ ccw)

    def __post_init__(self):
        for name in _ROTOR_GEOMETRY:
            value = getattr(self, name)
            try:
                rotors = tuple(float(v) for v in value)
            except (TypeError, ValueError):  # not numbers, or traced (a TypeError)
                rotors = ()
            if len(rotors) != 4:
                raise ValueError(
                    f"PX4Params.{name} must be 4 numbers (the rotor geometry is a compile-time "
                    f"constant, not traced), got {value!r}"
                )
            object.__setattr__(self, name, rotors)


@pytree_dataclass
class ControllerState:
    """Integrators and the previous measurements the derivative terms difference against.

    Fields are ``(3,)`` arrays at the interface; inside the simulator's substep loop the same
    record holds ``geometry.Vec3`` components (module docstring of ``geometry``)."""

    velocity_integral: jnp.ndarray  # (3,) m/s^2, world frame
    rate_integral: jnp.ndarray  # (3,) normalised torque
    previous_velocity: jnp.ndarray  # (3,) m/s
    previous_rates: jnp.ndarray  # (3,) rad/s

    def _fields(self) -> tuple:
        return (self.velocity_integral, self.rate_integral, self.previous_velocity, self.previous_rates)

    def components(self) -> ControllerState:
        return ControllerState(*(Vec3.of(v) for v in self._fields()))

    def arrays(self) -> ControllerState:
        return ControllerState(*(Vec3.of(v).array() for v in self._fields()))


def initial_state(velocity: jnp.ndarray, rates: jnp.ndarray) -> ControllerState:
    zeros = jnp.zeros(3, dtype=jnp.float32)
    return ControllerState(zeros, zeros, jnp.asarray(velocity, jnp.float32), jnp.asarray(rates, jnp.float32))


def position_control(px4: PX4Params, position_sp, position):
    """P position controller: velocity setpoint towards a position setpoint (MPC_XY_P, MPC_Z_P)."""
    gain = Vec3(px4.xy_pos_p, px4.xy_pos_p, px4.z_pos_p)
    return geometry.like(gain * (Vec3.of(position_sp) - Vec3.of(position)), position)


def limit_velocity_setpoint(px4: PX4Params, velocity_sp: Vec3) -> Vec3:
    """Horizontal speed to MPC_XY_VEL_MAX (keeping direction), climb and sink to their limits."""
    scale = jnp.minimum(1.0, px4.xy_vel_max / jnp.maximum(geometry.norm(velocity_sp[:2]), 1e-9))
    z = jnp.clip(velocity_sp.z, -px4.z_vel_max_down, px4.z_vel_max_up)
    return Vec3(velocity_sp.x * scale, velocity_sp.y * scale, z)


def _limit_tilt(body_z: Vec3, tilt_max: float) -> Vec3:
    """ControlMath::limitTilt: rotate body_z towards vertical until its tilt is <= tilt_max."""
    h_norm = jnp.maximum(geometry.norm(body_z[:2]), 1e-9)
    limited = Vec3(
        body_z.x / h_norm * jnp.sin(tilt_max), body_z.y / h_norm * jnp.sin(tilt_max), jnp.cos(tilt_max)
    )
    too_tilted = body_z.z < jnp.cos(tilt_max)
    return Vec3(*(jnp.where(too_tilted, a, b) for a, b in zip(limited, body_z, strict=True)))


def velocity_control(
    px4: PX4Params,
    hover_thrust: float,
    gravity: float,
    integral: Vec3,
    velocity_sp: Vec3,
    velocity: Vec3,
    acceleration: Vec3,
    dt: float,
) -> tuple[Vec3, Vec3]:
    """PositionControl::_velocityControl + _accelerationControl.

    Returns the thrust vector (world frame, normalised so that ``hover_thrust`` holds a hover)
    and the updated velocity integrator."""
    p = Vec3(px4.xy_vel_p, px4.xy_vel_p, px4.z_vel_p)
    i = Vec3(px4.xy_vel_i, px4.xy_vel_i, px4.z_vel_i)
    d = Vec3(px4.xy_vel_d, px4.xy_vel_d, px4.z_vel_d)
    error = velocity_sp - velocity
    acc_sp = p * error + integral - d * acceleration

    # _accelerationControl: tilt the thrust axis to produce the horizontal acceleration.
    body_z = Vec3(acc_sp.x, acc_sp.y, gravity)
    body_z = _limit_tilt(body_z / geometry.norm(body_z), px4.tilt_max)
    collective = (acc_sp.z + gravity) * (hover_thrust / gravity) / body_z.z
    collective = jnp.maximum(collective, px4.thrust_min)
    thrust = body_z * collective

    # Integrator anti-windup in vertical direction.
    z_saturated = ((thrust.z <= px4.thrust_min) & (error.z <= 0.0)) | (
        (thrust.z >= px4.thrust_max) & (error.z >= 0.0)
    )
    error_z = jnp.where(z_saturated, 0.0, error.z)

    # Prioritise vertical control while keeping a horizontal margin (MPC_THR_XY_MARG).
    xy_norm = geometry.norm(thrust[:2])
    allocated_xy = jnp.minimum(xy_norm, px4.thrust_xy_margin)
    z = jnp.minimum(thrust.z, jnp.sqrt(px4.thrust_max**2 - allocated_xy**2))
    xy_max = jnp.sqrt(jnp.maximum(px4.thrust_max**2 - z**2, 0.0))
    xy_scale = jnp.minimum(1.0, xy_max / jnp.maximum(xy_norm, 1e-9))
    thrust = Vec3(thrust.x * xy_scale, thrust.y * xy_scale, z)

    # Tracking anti-windup for the horizontal direction.
    acc_xy_produced = (thrust.x * (gravity / hover_thrust), thrust.y * (gravity / hover_thrust))
    acc_xy = acc_sp[:2]
    produced_less = geometry.dot(acc_xy, acc_xy) > geometry.dot(acc_xy_produced, acc_xy_produced)
    error_x, error_y = (
        e - (2.0 / px4.xy_vel_p) * (a - jnp.where(produced_less, a_produced, a))
        for e, a, a_produced in zip(error[:2], acc_xy, acc_xy_produced, strict=True)
    )

    integral = integral + Vec3(error_x, error_y, error_z) * i * dt
    integral = Vec3(integral.x, integral.y, jnp.clip(integral.z, -gravity, gravity))
    return thrust, integral


def thrust_to_attitude(thrust: Vec3, yaw_sp: float = 0.0) -> tuple[geometry.Quat, jnp.ndarray]:
    """ControlMath::thrustToAttitude: attitude setpoint quaternion whose body z axis points
    along the thrust vector with the given yaw, and the collective thrust (its norm)."""
    collective = geometry.norm(thrust)
    body_z = thrust / jnp.maximum(collective, 1e-9)
    y_course = Vec3(-jnp.sin(yaw_sp), jnp.cos(yaw_sp), 0.0)
    body_x = geometry.cross(y_course, body_z)
    body_x = body_x / jnp.maximum(geometry.norm(body_x), 1e-9)
    body_y = geometry.cross(body_z, body_x)
    return geometry.from_axes(body_x, body_y, body_z), collective


def attitude_control(px4: PX4Params, attitude: geometry.Quat, attitude_sp: geometry.Quat) -> Vec3:
    """AttitudeControl::update: body-rate setpoint from the quaternion error, rate-limited."""
    error = geometry.multiply(geometry.conjugate(attitude), attitude_sp)
    sign = jnp.where(error.w < 0, -1.0, 1.0)  # canonical: shortest rotation
    rate_sp = 2.0 * (error.vector * sign) * Vec3(*px4.attitude_p)
    return Vec3(*(jnp.clip(r, -limit, limit) for r, limit in zip(rate_sp, px4.rate_max, strict=True)))


def rate_control(
    px4: PX4Params,
    integral: Vec3,
    rate_sp: Vec3,
    rates: Vec3,
    angular_acceleration: Vec3,
    dt: float,
) -> tuple[Vec3, Vec3]:
    """RateControl::update: PID on body rates (D on the measurement), normalised torque out."""
    error = rate_sp - rates
    torque = Vec3(*px4.rate_p) * error + integral - Vec3(*px4.rate_d) * angular_acceleration
    # RateControl::updateIntegral: shrink the I gain for large errors, constrain to the limit.
    factor = Vec3(*(jnp.maximum(0.0, 1.0 - (e / math.radians(400.0)) ** 2) for e in error))
    candidate = integral + factor * Vec3(*px4.rate_i) * error * dt
    integral = Vec3(
        *(jnp.clip(c, -limit, limit) for c, limit in zip(candidate, px4.rate_int_lim, strict=True))
    )
    return torque, integral


def mixer_matrix(px4: PX4Params) -> jnp.ndarray:
    """ControlAllocationPseudoInverse: per-rotor outputs from [roll, pitch, yaw, thrust].

    The effectiveness matrix comes from the airframe's CA_ROTOR*_PX/PY/KM (CT = 1, it cancels in
    the normalisation), turned from PX4's FRD into our FLU, and the columns are normalised as
    PX4's ``normalizeControlAllocationMatrix`` does, so the rate gains keep their PX4 meaning."""
    x = jnp.asarray(px4.ca_rotor_px, dtype=jnp.float32)
    y = -jnp.asarray(px4.ca_rotor_py, dtype=jnp.float32)  # FRD y right -> FLU y left
    km = jnp.asarray(px4.ca_rotor_km, dtype=jnp.float32)
    effectiveness = jnp.stack([y, -x, -km, jnp.ones(4)])
    mix = jnp.linalg.pinv(effectiveness)  # (4 rotors, 4 axes)
    half = mix.shape[0] / 2.0
    roll_pitch_scale = jnp.maximum(
        jnp.sqrt(jnp.sum(mix[:, 0] ** 2) / half), jnp.sqrt(jnp.sum(mix[:, 1] ** 2) / half)
    )
    yaw_scale = jnp.max(mix[:, 2])
    thrust_scale = jnp.mean(mix[:, 3])
    return mix / jnp.array([roll_pitch_scale, roll_pitch_scale, yaw_scale, thrust_scale])


#: ControlAllocationSequentialDesaturation: an actuator whose share of an axis is below this is
#: not used to desaturate along it (avoids large gains), and yaw may use 15 % above the maximum.
_WEAK_EFFECTIVENESS = 0.2
_MINIMUM_YAW_MARGIN = 0.15


def _desaturation_gain(direction: tuple, outputs: tuple, upper: float) -> jnp.ndarray:
    """computeDesaturationGain: the step along ``direction`` that best unsaturates ``outputs``
    (the smallest and largest per-actuator steps back into [0, upper], summed)."""
    k_min, k_max = 0.0, 0.0
    for d, u in zip(direction, outputs, strict=True):
        usable = jnp.abs(d) >= _WEAK_EFFECTIVENESS
        safe_d = jnp.where(usable, d, 1.0)
        k = jnp.where(u < 0.0, -u / safe_d, jnp.where(u > upper, (upper - u) / safe_d, 0.0))
        k = jnp.where(usable, k, 0.0)
        k_min, k_max = jnp.minimum(k_min, k), jnp.maximum(k_max, k)
    return k_min + k_max


def _desaturate(direction: tuple, outputs: tuple, upper: float = 1.0, reduce_only: bool = False) -> tuple:
    """desaturateActuators: a full step then half a step along ``direction``. ``reduce_only``
    is PX4's ``increase_only`` for its negative (FRD) thrust column: when the full step would raise
    thrust, nothing is done (PX4 returns before both steps); the half step is not limited."""
    def along(outputs, gain):
        gain = jnp.where(skip, 0.0, gain)
        return tuple(u + gain * d for u, d in zip(outputs, direction, strict=True))

    full = _desaturation_gain(direction, outputs, upper)
    skip = (full > 0.0) if reduce_only else jnp.zeros((), bool)
    outputs = along(outputs, full)
    return along(outputs, 0.5 * _desaturation_gain(direction, outputs, upper))


def mix(mixer: jnp.ndarray, torque: Vec3, collective: jnp.ndarray) -> tuple[jnp.ndarray, ...]:
    """Per-rotor outputs in [0, 1]: ControlAllocationSequentialDesaturation::mixAirmodeDisabled
    (MC_AIRMODE 0, PX4's default), from PX4-Autopilot's control_allocator.

    Roll, pitch and thrust are mixed first; thrust is reduced (never raised) and then roll and
    pitch are scaled back to unsaturate; yaw is added last and given up first (mixYaw), with a
    15 % margin above full output, then thrust reduced again; finally the outputs are clipped.

    As in PX4, when roll and pitch saturate together the roll step can remove the roll torque
    entirely (the gain is the sum of the smallest and largest per-actuator steps), e.g. torque
    (0.8, 0.8, 0) at thrust 0.7 keeps pitch and no roll. Under random +-3 m/s horizontal setpoints
    changed every 0.1 s, none of 2000 six-second flights tilts past 60 degrees
    (tests/test_physics.py); docs/spec.md, section 2."""
    rotors = range(mixer.shape[-2])
    roll, pitch, yaw, thrust = (tuple(mixer[r, axis] for r in rotors) for axis in range(4))
    outputs = tuple(roll[r] * torque.x + pitch[r] * torque.y + thrust[r] * collective for r in rotors)
    outputs = _desaturate(thrust, outputs, reduce_only=True)
    outputs = _desaturate(roll, outputs)
    outputs = _desaturate(pitch, outputs)
    outputs = tuple(u + yaw[r] * torque.z for r, u in zip(rotors, outputs, strict=True))
    outputs = _desaturate(yaw, outputs, upper=1.0 + _MINIMUM_YAW_MARGIN)
    outputs = _desaturate(thrust, outputs, reduce_only=True)
    return tuple(jnp.clip(u, 0.0, 1.0) for u in outputs)


def cascade(
    px4_params: PX4Params,
    iris: IrisParams,
    mixer: jnp.ndarray,
    state: ControllerState,
    velocity_sp,
    velocity,
    attitude,
    body_rates,
    dt: float,
    armed: jnp.ndarray,
):
    """The whole cascade for one controller tick: per-rotor thrust commands in [0, 1] and the new
    controller state. ``mixer`` is ``mixer_matrix(px4_params)`` (computed once per control step).
    Disarmed (``armed == 0``) the motors stop and the integrators stay at zero, as on PX4.

    Takes arrays (``(4,)`` commands and an array ``ControllerState`` out) or ``geometry``
    components (a tuple of four commands and a component ``ControllerState`` out)."""
    as_arrays = not isinstance(velocity, Vec3)
    state = state.components()
    velocity, body_rates = Vec3.of(velocity), Vec3.of(body_rates)
    acceleration = (velocity - state.previous_velocity) / dt
    angular_acceleration = (body_rates - state.previous_rates) / dt
    thrust, vel_int = velocity_control(
        px4_params, iris.hover_thrust, iris.gravity, state.velocity_integral,
        limit_velocity_setpoint(px4_params, Vec3.of(velocity_sp)), velocity, acceleration, dt,
    )  # fmt: skip
    attitude_sp, collective = thrust_to_attitude(thrust)
    rate_sp = attitude_control(px4_params, geometry.Quat.of(attitude), attitude_sp)
    torque, rate_int = rate_control(
        px4_params, state.rate_integral, rate_sp, body_rates, angular_acceleration, dt
    )
    commands = tuple(c * armed for c in mix(mixer, torque, collective))
    controller = ControllerState(vel_int * armed, rate_int * armed, velocity, body_rates)
    return (jnp.stack(commands), controller.arrays()) if as_arrays else (commands, controller)
