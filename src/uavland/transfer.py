"""Transfer: a policy flown on MuJoCo with the task's measures (docs/spec.md, section 5).

``evaluate_on_backend(policy, fleet, starts)`` flies one episode from each start on a
``MujocoFleet`` (all starts side by side, one MuJoCo world) or any ``Backend`` (one after the
other), each step the task's one host-side step on a backend (``uavland.task.stepping``, as the
Gymnasium env and the policy nodes fly it), and returns its ``Episodes``, as the embedded
simulator's ``uavland.evaluation.rollout`` does, so ``uavland.evaluation.summarize`` gives the
same measures. Test
conditions can be randomised (``uavland.task.randomization``): each episode's vehicle, wind and
sensor noise are drawn from its key with the same functions the training path uses. The same
holds for ``realism`` (``uavland.task.realism``, docs/realism.md): the estimate, the latency of
observations and setpoints, wind, ground effect and the episode's vehicle come from the same
functions and keys as on the embedded simulator (``envs.functional``), the forces through
``xfrc_applied`` as every external force here. ``film(task)`` is the episode ``uavland render``
films (``uavland.backends.mujoco.render.render_landings``'s ``fly``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from uavland.backends.base import Backend
from uavland.backends.mujoco.sim import MujocoBackend, MujocoFleet
from uavland.evaluation import Episodes
from uavland.task import landing, stepping
from uavland.task import randomization as dr
from uavland.task import realism as rl
from uavland.vehicle.iris import IrisParams


class _RandomizationFunctions(NamedTuple):
    """The randomisation's draws over a batch of vehicles, compiled (``_randomization_functions``)."""

    #: (iris, keys) -> each episode's conditions (``dr.sample_episode``).
    sample: Callable
    #: (conditions) -> (conditions one control step on, this step's observation noise).
    advance: Callable
    #: (conditions) -> each vehicle's wind and gust force now, N, world.
    force: Callable


@functools.lru_cache(maxsize=8)
def _randomization_functions(r: dr.Randomization, control_dt: float) -> _RandomizationFunctions:
    """The randomisation's draws over a batch of vehicles, compiled once per ``r``."""
    return _RandomizationFunctions(
        sample=jax.jit(jax.vmap(lambda iris, k: dr.sample_episode(r, iris, k), in_axes=(None, 0))),
        advance=jax.jit(jax.vmap(lambda c: dr.advance(r, c, control_dt))),
        force=jax.jit(jax.vmap(dr.external_force)),
    )


class _RealismFunctions(NamedTuple):
    """Realism's part of reset and step over a batch of vehicles, compiled (``_realism_functions``)."""

    #: (preset, irises, true obs, keys) -> (episode state, first observation seen, hover trim).
    sample: Callable
    #: (preset, state, setpoints) -> (state, setpoint flown after the hold, setpoint held before
    #: it, substeps it is held, wind + ground-effect force).
    before: Callable
    #: (preset, state, true obs) -> (state, the observation the agent sees).
    observe: Callable


@functools.lru_cache(maxsize=8)
def _realism_functions(task: landing.LandingParams, control_dt: float, substeps: int) -> _RealismFunctions:
    """Realism's part of reset and step (as ``envs.functional``'s) over a batch of vehicles,
    compiled once per task; the preset is an argument (any preset, one compilation)."""

    def sample(r, iris, obs, key):  # functional.reset_to: the realism draws use fold_in(key, 2)
        state, seen = rl.sample(r, iris, obs, jax.random.fold_in(key, 2))
        return state, seen, rl.hover_trim(r, state)

    def before(r, state, setpoint):  # functional._realism_before
        state, flown, held, hold = rl.setpoints(r, state, setpoint, substeps)
        state, wind = rl.wind_force(r, state, control_dt)
        return state, flown, held, hold, wind + rl.ground_effect_force(r, task, state.iris, state.true_obs[0])

    return _RealismFunctions(
        sample=jax.jit(jax.vmap(sample, in_axes=(None, 0, 0, 0))),
        before=jax.jit(jax.vmap(before, in_axes=(None, 0, 0))),
        observe=jax.jit(jax.vmap(lambda r, s, o: rl.observe(r, s, o, control_dt), in_axes=(None, 0, 0))),
    )


class _OneByOne:
    """A ``Backend`` seen as a fleet of one (for backends without a batched form)."""

    def __init__(self, backend: Backend):
        self.backend, self.n, self.control_dt = backend, 1, backend.control_dt

    def reset(self, positions) -> None:
        self.backend.reset(np.asarray(positions)[0])

    def step(self, setpoints, external_force=None) -> None:
        if external_force is None:
            self.backend.step(np.asarray(setpoints)[0])
        else:
            self.backend.step(np.asarray(setpoints)[0], external_force=np.asarray(external_force)[0])

    def read(self):
        position, velocity = self.backend.read()
        return np.asarray(position)[None], np.asarray(velocity)[None]


def evaluate_on_backend(
    policy: Callable,
    backend: MujocoFleet | Backend,
    starts,
    task: landing.LandingParams | None = None,
    randomization: dr.Randomization | None = None,
    key: jax.Array | None = None,
    record_trajectory: bool = False,
    record_impact: bool = False,
    on_substep: Callable[[MujocoFleet], None] | None = None,
    realism: rl.Realism | str | None = None,
):
    """Fly one episode of ``policy`` from each world start (n, 3) and return ``Episodes``
    (and the true observations, (steps + 1, n, 6), if ``record_trajectory``; and each episode's
    largest platform contact force in N, (n,), if ``record_impact``: ``MujocoFleet`` with
    ``platform_collision``).

    ``policy`` maps a batch of observations (k, 6) to actions (k, 2) (numpy or JAX; actions are
    clipped to [-1, 1] as the task does). ``task`` (default ``LandingParams()``): a ``MujocoFleet``
    must be built for its platform and gear height (the fleet knows no task). A ``MujocoFleet`` of
    any size flies the starts in chunks of its size; another ``Backend`` one at a time. With
    ``randomization`` (needs ``key``), each episode draws its vehicle (``MujocoFleet`` only), wind
    and observation noise. With ``realism`` (a preset name or ``Realism``; needs ``key`` and a
    ``MujocoFleet``) the policy sees the preset's estimate and its setpoints arrive late, under the
    preset's air and vehicle: with the keys ``envs.functional.reset_to`` gets
    (``jax.random.split(key, n)``), the episodes draw what the embedded simulator's draw.
    ``on_substep(fleet)`` runs after every physics step (``MujocoFleet`` only; videos use it)."""
    r = randomization or dr.OFF
    realism = rl.from_options(realism)
    starts = np.asarray(starts, np.float64)
    if starts.ndim != 2 or starts.shape[1] != 3 or not np.all(np.isfinite(starts)):
        raise ValueError(f"starts must be a finite (n, 3) array of world positions, got shape {starts.shape}")
    if (r.enabled or realism is not None) and key is None:
        raise ValueError("randomization or realism is on: pass key= to draw the episodes' conditions")
    if isinstance(backend, MujocoBackend):
        backend = backend.fleet
    fleet = backend if isinstance(backend, MujocoFleet) else _OneByOne(backend)
    if not isinstance(fleet, MujocoFleet):
        for wanted, what in ((r.vehicle, "vehicle randomisation"), (record_impact, "record_impact"),
                             (on_substep is not None, "on_substep"),
                             (realism is not None, "realism (a setpoint held within a step)")):  # fmt: skip
            if wanted:
                raise ValueError(f"{what} needs a MujocoFleet or MujocoBackend, got {type(backend).__name__}")
    elif record_impact and not fleet.platform_collision:
        raise ValueError("record_impact needs platform_collision=True")
    task = task or landing.LandingParams()
    scene = (task.platform, task.gear_height)
    if isinstance(fleet, MujocoFleet) and scene != (fleet.platform, fleet.gear_height):
        raise ValueError(
            "the task's platform (platform_center, platform_half_size, red_half_size) or gear_height "
            "differ from the MuJoCo scene's: build the fleet for this task, "
            "MujocoFleet(n, platform=task.platform, gear_height=task.gear_height)"
        )
    keyed = r.enabled or realism is not None
    keys = jax.random.split(key, len(starts)) if keyed else [None] * len(starts)
    chunks = [
        _fly(policy, fleet, starts[i : i + fleet.n], keys[i : i + fleet.n], task, r, on_substep, realism)
        for i in range(0, len(starts), fleet.n)
    ]
    episodes = jax.tree.map(lambda *parts: np.concatenate(parts), *[c[0] for c in chunks])
    out = [episodes]
    if record_trajectory:
        out.append(np.concatenate([c[1] for c in chunks], axis=1))
    if record_impact:
        out.append(np.concatenate([c[2] for c in chunks]))
    return out[0] if len(out) == 1 else tuple(out)


def _fly(policy, fleet, starts, keys, task: landing.LandingParams, r: dr.Randomization, on_substep=None,
         realism: rl.Realism | None = None):  # fmt: skip
    """One chunk of at most ``fleet.n`` episodes, side by side; finished episodes keep flying
    but their measures are frozen at the step they ended (as ``evaluation.rollout`` does)."""
    n, k = fleet.n, len(starts)
    if k < n:  # pad the last chunk with copies of its first start; dropped afterwards
        starts = np.concatenate([starts, np.repeat(starts[:1], n - k, axis=0)])
        keys = list(keys) + [keys[0]] * (n - k)
    f = _randomization_functions(r, fleet.control_dt)
    # On a solid platform a gear contact is the touchdown (Stepper's default), also when a tilted
    # vehicle strikes the platform with one foot while its body origin is still above the
    # touchdown height.
    stepper = stepping.Stepper(task, fleet, batched=True)
    collision = stepper.contact_touchdown
    iris = fleet.sim.iris if isinstance(fleet, MujocoFleet) else IrisParams()
    conditions = f.sample(iris, jnp.stack(keys)) if r.enabled else None
    irises = None  # batched: the episodes' vehicles, where they are drawn
    if r.vehicle:
        irises = conditions.iris
    true_obs = stepper.observe(starts, np.zeros((n, 3)))
    trim, episode = None, None  # realism's hover trim and its per-episode state
    if realism is not None:
        g = _realism_functions(task, fleet.control_dt, fleet.sim.substeps)
        if irises is None:
            irises = jax.tree.map(lambda x: jnp.broadcast_to(jnp.asarray(x, jnp.float32), (n,)), iris)
        episode, seen, trim = g.sample(realism, irises, true_obs, jnp.stack(keys))
        irises = episode.iris
    if isinstance(fleet, MujocoFleet):
        vehicles = [iris] * n
        if irises is not None:
            vehicles = [jax.tree.map(lambda x, i=i: x[i], irises) for i in range(n)]
        fleet.set_vehicles(vehicles)

    trimmed = {} if trim is None else {"velocity_integral": np.asarray(trim)}
    state, true_obs = stepper.reset(starts, **trimmed)
    if episode is None:
        seen = true_obs
    done = np.zeros(n, bool)
    total = np.zeros(n)
    end: dict[str, np.ndarray] = {}
    # The impact: the largest platform force up to one agent step after the episode's end (the
    # feet touch just after the body crosses the touchdown height, see model.FOOT_CLEARANCE).
    impact, settled = np.zeros(n), np.zeros(n, bool)
    trajectory = [np.asarray(true_obs)]
    for _ in range(task.max_steps):
        action = jnp.clip(jnp.asarray(policy(np.asarray(seen)), jnp.float32).reshape(n, 2), -1.0, 1.0)
        force, noise = None, 0.0
        if conditions is not None:
            force = np.asarray(f.force(conditions))
            conditions, noise = f.advance(conditions)
        setpoints = stepper.setpoint(seen, action)
        late = {}
        if episode is not None:  # the setpoint queue, the wind and the ground effect
            episode, flown, held, hold, air = g.before(realism, episode, jnp.asarray(setpoints))
            setpoints, late = (
                np.asarray(flown),
                {"held_setpoints": np.asarray(held), "hold_substeps": np.asarray(hold)},
            )
            force = np.asarray(air) if force is None else force + np.asarray(air)
        if on_substep is not None:
            late["on_substep"] = on_substep
        state, true_obs, reward, terminated, truncated, info = stepper.advance(
            state, action, setpoints, external_force=force, **late
        )
        if collision:
            impact = np.where(settled, impact, fleet.peak_platform_force)
            settled = settled | done  # ended before this step: its window closes now
        info = {**info, "length": np.asarray(state.step)}
        for name, value in info.items():
            end[name] = np.where(done, end.get(name, value), value)
        total += np.where(done, 0.0, reward)
        done = done | terminated | truncated
        seen = true_obs  # what the agent sees next; the measures above use the truth
        if episode is not None:
            episode, seen = g.observe(realism, episode, true_obs)
        seen = seen + noise
        trajectory.append(true_obs)
        if done.all() and (settled.all() or not collision):
            break
    trajectory += [trajectory[-1]] * (task.max_steps + 1 - len(trajectory))  # hold after the end
    episodes = Episodes(
        total.astype(np.float32), end["length"], end["touchdown"], end["landed"], end["red_zone"],
        end["touchdown_speed"], end["distance_to_center"],
    )  # fmt: skip
    return jax.tree.map(lambda x: x[:k], episodes), np.stack(trajectory)[:, :k], impact[:k]


def evaluate_on_mujoco(
    policies: dict[str, Callable],
    starts,
    task: landing.LandingParams | None = None,
    platform_collision: bool = False,
    randomization: dr.Randomization | None = None,
    seed: int = 0,
    vehicles: int = 100,
    realism: rl.Realism | str | None = None,
) -> dict[str, dict[str, float]]:
    """``uavland eval --backend mujoco``: each policy's measures (docs/spec.md, section 5) on MuJoCo, from
    the same starts (flown ``vehicles`` at a time), under the same drawn conditions for every policy.
    With ``platform_collision`` also ``peak_platform_force``: the mean over landings of the
    largest normal force of the platform on the feet (N; the
    iris's weight, ``IrisParams().weight``, is 15.2 N). With ``realism``
    the episodes' draws are ``evaluation.condition_keys(PRNGKey(seed), n)``: the ones
    ``uavland eval --realism`` flies on the embedded simulator."""
    from uavland.evaluation import summarize

    task = task or landing.LandingParams()
    starts = np.asarray(starts)
    realism = rl.from_options(realism)
    fleet = MujocoFleet(min(vehicles, len(starts)), platform=task.platform, gear_height=task.gear_height,
                        platform_collision=platform_collision)  # fmt: skip
    key = jax.random.PRNGKey(seed) if randomization is not None and randomization.enabled else None
    if realism is not None:  # condition_keys' key: split apart from the starts' keys
        key = jax.random.fold_in(jax.random.PRNGKey(seed), 1)
    results = {}
    for name, policy in policies.items():
        out = evaluate_on_backend(
            policy, fleet, starts, task, randomization, key, record_impact=platform_collision, realism=realism
        )
        episodes, impact = out if platform_collision else (out, None)
        results[name] = summarize(episodes)
        if impact is not None:  # the landing's impact: a measure only a contact can give
            results[name]["peak_platform_force"] = float(np.mean(impact[np.asarray(episodes.landed, bool)]))
    return results


def film(task: landing.LandingParams | None = None) -> Callable:
    """The ``fly`` of ``uavland.backends.mujoco.render.render_landings`` for the static task: one
    episode of ``task`` (default ``LandingParams()``) by ``evaluate_on_backend``, on a fleet built
    for its platform and gear height."""
    task = task or landing.LandingParams()

    def fly(policy, fleet: MujocoFleet, start, on_substep):
        return evaluate_on_backend(policy, fleet, start, task=task, on_substep=on_substep)

    return fly
