"""``uavland render``: a video of evaluation landings (MuJoCo's renderer, or matplotlib).

    uavland render runs/sac --out landing.mp4            # a trained run's policy, 3 landings
    uavland render pd --out pd.gif --episodes 2          # the scripted PD baseline
    uavland render tracking --env uavland/MovingPlatform-v0 --out moving.mp4   # the moving platform

With MuJoCo installed the video comes from its offscreen renderer (chase camera, platform, the
flown path); without it, or with ``--backend embedded``, from the embedded simulator's
matplotlib flight plot, one frame per agent step.
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

from uavland.baselines import BASELINES
from uavland.envs.tasks import ENV_IDS

BUILTIN_POLICIES = tuple(BASELINES)


def add_parser(sub) -> None:
    p = sub.add_parser("render", help="write a video (.mp4 or .gif) of evaluation landings")
    p.add_argument(
        "policy", help=f"a run folder written by `uavland train`, or one of {list(BUILTIN_POLICIES)}"
    )
    p.add_argument("--out", type=Path, required=True, help="video file to write: .mp4 or .gif")
    p.add_argument("--episodes", type=int, default=3, help="landings to film, one after another (default 3)")
    p.add_argument("--seed", type=int, default=1, help="seed of the default start positions (default 1)")
    p.add_argument("--backend", choices=("mujoco", "embedded"), default="mujoco",
                   help="mujoco (default; its renderer) or embedded (matplotlib flight plot)")  # fmt: skip
    p.add_argument("--view", choices=("chase", "overview"), default="chase", help="camera (default chase)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--fps", type=int, default=25, help="frames per second of flight (default 25, real time)")
    p.add_argument("--platform-collision", action="store_true", help="the platform is a contact surface")
    p.add_argument("--shadows", action="store_true", help="render shadows (about twice as slow in software)")
    p.add_argument("--env", choices=ENV_IDS, default=None,
                   help=f"the task (default: the run's; {ENV_IDS[0]} for a built-in policy). On "
                   f"{ENV_IDS[1]} the platform moves (and collides) and the video runs on after a "
                   "landing, the vehicle riding the deck")  # fmt: skip
    p.add_argument("--trajectory", default=None,
                   help=f"with {ENV_IDS[1]}: the platform's path (line, circle, figure-eight, random; "
                   "default line), at its default speed")  # fmt: skip
    p.set_defaults(func=run_render)


def load_any_policy(name: str, with_env: bool = False):
    """A built-in baseline by name, or the policy of a run folder (``uavland.policy``); and the
    task it was trained on (and, ``with_env``, that task's id)."""
    from uavland import baselines
    from uavland.task.landing import LandingParams

    if name in BUILTIN_POLICIES:
        task = LandingParams()
        builtin = baselines.make(name, task.max_horizontal_speed)
        return (builtin, task, None) if with_env else (builtin, task)
    from uavland.policy import load_policy

    policy = load_policy(name)
    task, env = LandingParams(), None
    if Path(name).is_dir() and (Path(name) / "config.json").is_file():
        from uavland.agents import run

        config = run.read_config(name)
        task, env = config.task, config.env
    return (policy, task, env) if with_env else (policy, task)


def run_render(args) -> int:
    import jax

    from uavland import evaluation
    from uavland.envs import functional

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.out.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"--out must end in .mp4 or .gif, got {str(args.out)!r}")
    if args.width < 16 or args.height < 16:
        raise ValueError(f"--width and --height must be >= 16 pixels, got {args.width} x {args.height}")
    policy, task, trained_env = load_any_policy(args.policy, with_env=True)
    env = args.env or trained_env or ENV_IDS[0]
    moving = env == ENV_IDS[1]
    if args.trajectory is not None and not moving:
        raise ValueError(f"--trajectory {args.trajectory!r} needs --env {ENV_IDS[1]}")
    motion = None
    if moving:
        from uavland.envs import moving_gym

        path = {} if args.trajectory is None else {"trajectory": args.trajectory}
        motion = moving_gym.platform_motion(path, task)
    starts = evaluation.default_starts(
        functional.EnvParams(task=task), jax.random.PRNGKey(args.seed), args.episodes
    )
    backend = args.backend
    if backend == "mujoco":
        os.environ.setdefault("MUJOCO_GL", "egl")
        try:
            from uavland.backends.mujoco import MujocoFleet
            from uavland.backends.mujoco.render import render_landings
        except ImportError as err:
            print(
                f"uavland render: {err}; falling back to the embedded simulator's flight plot",
                file=sys.stderr,
            )
            backend = "embedded"
    if backend == "mujoco":
        scene = {"platform": task.platform, "gear_height": task.gear_height}  # the fleet knows no task
        if moving:  # the moving deck is real: it always collides (docs/moving.md)
            from uavland.backends.mujoco.moving import MovingPlatformFleet
            from uavland.envs.moving_mujoco import film

            fleet, fly = MovingPlatformFleet(1, **scene), film(motion, task)
        else:
            from uavland.transfer import film

            fleet, fly = MujocoFleet(1, **scene, platform_collision=args.platform_collision), film(task)
        frames, episodes = render_landings(
            policy, starts, fleet, args.width, args.height, args.fps, args.view, args.shadows, fly=fly
        )
        path = write_video(frames, args.out, args.fps)
    else:
        frames, episodes = flight_plot_frames(policy, task, starts, args.width, args.height, motion)
        path = write_video(frames, args.out, fps=10)
    m = evaluation.summarize(episodes)
    print(
        f"{path}: {m['episodes']} landings, success {m['success_rate']:.2f}, "
        f"red zone {m['red_zone_rate']:.2f}"
    )
    return 0


def flight_plot_frames(policy, task, starts, width: int, height: int, motion=None):
    """The fallback: each landing flown on the embedded simulator and drawn step by step with
    ``uavland.plotting`` (one frame per agent step; on the moving task, ``motion`` given, the
    flight relative to the deck). Returns ``(frames, Episodes)``."""
    import jax
    import numpy as np

    from uavland import evaluation, plotting
    from uavland.envs import functional, moving, tasks

    env = functional if motion is None else moving
    params = functional.EnvParams(task=task) if motion is None else moving.EnvParams(task=task, motion=motion)
    reset, step = jax.jit(env.reset_to), jax.jit(env.step)
    feed_forward = getattr(policy, "uses_platform_velocity", False)
    frames, ends = [], []
    for start in np.asarray(starts):
        state, obs = reset(params, start)
        path, info = [np.asarray(obs)], None
        for _ in range(task.max_steps):
            if feed_forward:
                raw = policy(np.asarray(obs), np.asarray(tasks.platform_velocity(state)))
            else:
                raw = policy(np.asarray(obs))
            action = np.clip(np.asarray(raw, np.float32), -1.0, 1.0)
            state, obs, _, terminated, truncated, info = step(params, state, action)
            path.append(np.asarray(obs))
            frames.append(_sized(plotting.flight_rgb(np.stack(path), task), width, height))
            if terminated or truncated:
                break
        frames += [frames[-1]] * 5
        ends.append({**jax.tree.map(np.asarray, info), "length": len(path) - 1})
    episodes = evaluation.Episodes(
        np.full(len(ends), np.nan, np.float32), *(np.array([e[name] for e in ends]) for name in (
            "length", "touchdown", "landed", "red_zone", "touchdown_speed", "distance_to_center"))
    )  # fmt: skip
    return frames, episodes


def _sized(frame, width: int, height: int):
    import numpy as np
    from PIL import Image

    return np.asarray(Image.fromarray(frame).resize((width, height)))


def write_video(frames, out: Path, fps: int) -> Path:
    """RGB frames as ``.mp4`` (imageio + imageio-ffmpeg, which ships its ffmpeg: the mujoco
    extra) or ``.gif`` (Pillow, which matplotlib already needs)."""
    from PIL import Image

    out = Path(out)
    if not frames:
        raise ValueError("no frames to write")
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"video file must end in .mp4 or .gif, got {out.name!r}")
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".gif":
        images = [Image.fromarray(f) for f in frames]
        images[0].save(out, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
        return out
    try:
        import imageio.v2 as imageio
    except ImportError as err:
        raise ValueError("writing .mp4 needs imageio and imageio-ffmpeg (pip install 'uavland[mujoco]'); "
                         "write a .gif instead") from err  # fmt: skip
    with warnings.catch_warnings():
        # imageio-ffmpeg starts ffmpeg with subprocess (fork + exec at once): JAX's warning about
        # forking a multithreaded process does not apply to a child that only execs.
        warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
        with imageio.get_writer(out, fps=fps, codec="libx264", quality=7, macro_block_size=8) as writer:
            for f in frames:
                writer.append_data(f)
    return out
