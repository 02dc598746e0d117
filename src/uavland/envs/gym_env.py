"""``uavland/Landing-v0``: the landing task as a Gymnasium environment.

A thin shell (the Brax/Gymnax pattern): it holds a state and calls pure functions. On the
embedded simulator one ``step`` is one compiled call of ``uavland.envs.functional.step``; on any
other backend (``uavland.backends.base.Backend``) it is one ``uavland.task.stepping.Stepper``
step, the task's one host-side step on a backend (the policy nodes and the transfer evaluation
fly the same).
"""

from __future__ import annotations

import functools
import multiprocessing
import sys
from typing import Any

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from uavland.backends.base import Backend
from uavland.envs import functional, tasks
from uavland.struct import from_mapping
from uavland.task import landing, stepping
from uavland.task import randomization as dr
from uavland.task import realism as rl


def compiled_for_params(fn):
    """``fn(params, *args)`` compiled once per distinct (hashable) ``params``, which it holds
    as constants: XLA then folds everything that depends only on them (the mixer, the motor
    lags' decay factors, the gains), which halves the cost of one agent step
    (docs/performance.md). Params holding arrays (unhashable) fall back to ``jax.jit(fn)``."""
    generic = jax.jit(fn)

    @functools.lru_cache(maxsize=32)
    def specialised(params):
        return jax.jit(functools.partial(fn, params))

    last = [None, None]  # (params, compiled): skips hashing the params on every step

    def call(params, *args):
        if params is not last[0]:
            try:
                last[:] = [params, specialised(params)]
            except TypeError:
                return generic(params, *args)
        return last[1](*args)

    return call


def _step_packed(params: functional.EnvParams, state: functional.EnvState, action: jnp.ndarray):
    """``functional.step`` with everything the agent gets in one float32 vector, so that a step
    costs one host transfer instead of one per array: [obs, reward, terminated, truncated, info
    values in sorted key order] (``_unpack`` reads it back)."""
    state, obs, reward, terminated, truncated, info = tasks.module_for(params).step(params, state, action)
    values = [obs, reward, terminated, truncated, *(info[key] for key in sorted(info))]
    return state, jnp.concatenate([jnp.ravel(v).astype(jnp.float32) for v in values])


def _info_layout(params, state, action) -> tuple[tuple[str, type], ...]:
    """(key, Python type) of each info value of ``functional.step``, from its traced shapes."""
    info = jax.eval_shape(tasks.module_for(params).step, params, state, action)[-1]
    kinds = {"b": bool, "i": int, "u": int}
    return tuple((key, kinds.get(np.dtype(info[key].dtype).kind, float)) for key in sorted(info))


def _unpack(packed: np.ndarray, layout: tuple[tuple[str, type], ...]):
    n = landing.OBSERVATION_SIZE
    rest = packed[n:].tolist()
    info = {key: kind(value) for (key, kind), value in zip(layout, rest[3:], strict=True)}
    return packed[:n], rest[0], bool(rest[1]), bool(rest[2]), info


def _reset_to_task(params, *args):
    """``reset_to`` of the task ``params`` belong to (``uavland.envs.tasks``)."""
    return tasks.module_for(params).reset_to(params, *args)


_reset_to = compiled_for_params(_reset_to_task)
_step = compiled_for_params(_step_packed)
_sample_start = jax.jit(landing.sample_start)

#: Bound of each observation component in the space (generous: the task never gets there; starts
#: and platforms beyond it are refused by ``landing.check_start`` / ``check_params``).
OBSERVATION_BOUND = landing.OBSERVATION_BOUND


def observation_space() -> gym.spaces.Box:
    return gym.spaces.Box(-OBSERVATION_BOUND, OBSERVATION_BOUND, (landing.OBSERVATION_SIZE,), np.float32)


def action_space() -> gym.spaces.Box:
    return gym.spaces.Box(-1.0, 1.0, (landing.ACTION_SIZE,), np.float32)


def task_params(task: landing.LandingParams | dict | None, options: dict[str, Any]) -> landing.LandingParams:
    """The task's parameters from a ``LandingParams``, a dict, and/or keyword options."""
    if isinstance(task, landing.LandingParams):
        base = {f: getattr(task, f) for f in task.__dataclass_fields__}
    else:
        base = dict(task or {})
    base.update(options)
    return landing.check_params(from_mapping(landing.LandingParams, base, "task"))


def check_action(action, n: int | None = None) -> np.ndarray:
    """Reject NaN, infinite, wrongly shaped or out-of-range actions with a clear error.

    Out-of-range actions are rejected, not clipped: on a real vehicle an action outside [-1, 1]
    is a bug in the policy, and silently clipping it hides that. Clip in your agent if you add
    exploration noise (SB3 and our agents do)."""
    a = np.asarray(action, dtype=np.float32)
    shape = (landing.ACTION_SIZE,) if n is None else (n, landing.ACTION_SIZE)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}: {action!r}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {action!r}")
    if np.any(np.abs(a) > 1.0):
        raise ValueError(f"action components must lie in [-1, 1], got {action!r}")
    return a


def check_start(start) -> np.ndarray:
    s = np.asarray(start, dtype=np.float32)
    if s.shape != (3,) or not np.all(np.isfinite(s)):
        raise ValueError(f"options['start'] must be a finite world position [x, y, z] in m, got {start!r}")
    return s


def refuse_fork() -> None:
    """``ValueError`` if this environment is being built by ``gymnasium.vector.AsyncVectorEnv`` to
    run its copies in processes started by ``fork``: JAX is initialised in this process by then,
    and a forked copy of XLA's threads deadlocks at its first compiled call (the vector env hangs).
    Detected from the caller (AsyncVectorEnv builds one environment in the parent first, before it
    starts any process), so that the refusal comes before any process exists."""
    from gymnasium.vector import AsyncVectorEnv

    frame = sys._getframe(1)
    for _ in range(8):  # LandingEnv.__init__ <- (wrappers, make) <- create_single_env <- AsyncVectorEnv
        frame = frame.f_back
        if frame is None:
            return
        owner = frame.f_locals.get("self")
        if frame.f_code.co_name == "__init__" and isinstance(owner, AsyncVectorEnv):
            context = frame.f_locals.get("context")
            method = context or multiprocessing.get_start_method()
            if method == "fork":
                raise ValueError(
                    "uavland/Landing-v0 cannot run in processes started by 'fork' (JAX deadlocks in a "
                    f"forked process; context={context!r}, so the start method is {method!r}). Use "
                    "gym.make_vec(..., vectorization_mode='async', vector_kwargs={'context': 'spawn'}) "
                    "or 'forkserver', or the default vectorization_mode (one batched call for all "
                    "vehicles, much faster than processes)"
                )
            return


class LandingEnv(gym.Env):
    """Land the iris on the platform (docs/spec.md, section 1).

    Args:
        backend: ``"embedded"`` (default), ``"mujoco"``, ``"ros"``, or a ``Backend`` instance.
        render_mode: ``None`` or ``"rgb_array"`` (a 3-D plot of the flight so far).
        task: a ``LandingParams`` or dict of its fields; keyword ``task_options`` override it
            (e.g. ``gymnasium.make("uavland/Landing-v0", descent_gain=1.0)``).
        backend_options: keyword arguments for a named backend.
        randomization: per-episode domain randomisation on the embedded simulator
            (``uavland.task.randomization``: a ``Randomization``, a dict of its fields or a preset
            name such as ``"robust"``); default off.
        realism: what the paper's agent saw (``uavland.task.realism``: ``"off"`` (default),
            ``"sitl"``, ``"field"`` or a ``Realism``), on the embedded simulator; docs/realism.md.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        backend: str | Backend = "embedded",
        render_mode: str | None = None,
        task: landing.LandingParams | dict | None = None,
        backend_options: dict | None = None,
        randomization: dr.Randomization | dict | str | None = None,
        realism: rl.Realism | str | None = None,
        **task_options: Any,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        refuse_fork()
        self.render_mode = render_mode
        self.params = functional.EnvParams(
            task=task_params(task, task_options), randomization=dr.from_options(randomization),
            realism=rl.from_options(realism),
        )
        if self.params.realism is not None and backend != "embedded":
            raise ValueError(
                f"realism is applied by the embedded simulator, not backend {backend!r}; evaluate "
                "MuJoCo under a preset with uavland.transfer.evaluate_on_backend("
                "realism=...) or uavland eval --backend mujoco --realism PRESET"
            )
        if self.params.randomization.enabled and backend != "embedded":
            raise ValueError(
                f"randomization is applied by the embedded simulator, not backend {backend!r}; "
                "evaluate other backends under randomised conditions with "
                "uavland.transfer.evaluate_on_backend"
            )
        self.observation_space = observation_space()
        self.action_space = action_space()
        self.backend = _make_backend(backend, backend_options or {})
        #: On a backend: its episode steps (``uavland.task.stepping``); None on the embedded simulator.
        self._stepper = None if self.backend is None else stepping.Stepper(self.task, self.backend)
        self._key = jax.random.PRNGKey(0)
        #: The episode's ``functional.EnvState`` on every backend (on one but the embedded
        #: simulator its ``sim`` is None: the vehicle's state is the backend's).
        self._state: functional.EnvState | None = None
        self._info_layout = None  # set at the first embedded step (_info_layout)
        self._trajectory: list[np.ndarray] = []

    @property
    def task(self) -> landing.LandingParams:
        return self.params.task

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        options = dict(options or {})
        start = options.pop("start", None)
        if options:
            raise KeyError(f"unknown reset option(s) {sorted(options)}; valid: ['start']")
        if start is None:
            self._key, key = jax.random.split(self._key)
            start = _sample_start(self.task, key)
        else:
            start = check_start(start)
            landing.check_start(self.task, start)
        if self.backend is None and (self.params.randomization.enabled or self.params.realism is not None):
            self._key, key = jax.random.split(self._key)
            self._state, obs = _reset_to(self.params, jnp.asarray(start), key)
        elif self.backend is None:
            self._state, obs = _reset_to(self.params, jnp.asarray(start))
        else:  # the vehicle's state is the backend's; the env holds the task's
            task_state, obs = self._stepper.reset(np.asarray(start))
            self._state = functional.EnvState(sim=None, task=task_state, obs=task_state.obs)
        obs = np.asarray(obs)
        self._trajectory = [obs]
        return obs, {}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        a = check_action(action)
        if self.backend is None:
            if self._info_layout is None:
                self._info_layout = _info_layout(self.params, self._state, a)
            self._state, packed = _step(self.params, self._state, a)
            obs, reward, terminated, truncated, info = _unpack(np.asarray(packed), self._info_layout)
        else:
            task_state, obs, reward, terminated, truncated, info = self._stepper.step(self._state.task, a)
            self._state = functional.EnvState(sim=None, task=task_state, obs=task_state.obs)
        self._trajectory.append(obs)
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from uavland import plotting

        return plotting.flight_rgb(np.stack(self._trajectory), self.task)

    def close(self):
        if self.backend is not None:
            self.backend.close()


def _make_backend(backend: str | Backend, options: dict) -> Backend | None:
    """None means the embedded simulator through the fused functional path."""
    if isinstance(backend, Backend):
        return backend
    if backend == "embedded":
        if options:
            raise KeyError(f"the embedded backend takes no backend_options, got {sorted(options)}")
        return None
    from uavland.backends import registry

    return registry.make(backend, **options)
