"""The Python half of simoun's gymnasium bridge (loaded by simoun-envs through pyo3).

Everything per pixel happens in NumPy or in Rust: these functions only call gymnasium and
hand back contiguous uint8 arrays.
"""

import json
import os
import site


def setup(site_dirs):
    """Makes the project's venv importable and the renderer headless; imports NumPy."""
    for d in site_dirs:
        site.addsitedir(d)
    # SDL's `dummy` driver gives all-black frames; `offscreen` renders for real.
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    # MuJoCo-based gymnasium envs (Meta-World) render headless through EGL.
    os.environ.setdefault("MUJOCO_GL", "egl")
    import numpy  # noqa: F401  (rust-numpy needs it importable)


def make(env_id, kwargs_json, imports):
    """`gymnasium.make(env_id, **kwargs)` after importing the packages that register it."""
    import importlib

    for module in imports:
        importlib.import_module(module)
    import gymnasium

    env = gymnasium.make(env_id, **json.loads(kwargs_json))
    space = env.action_space
    if isinstance(space, gymnasium.spaces.Box):
        action = ("box", [float(x) for x in space.low.ravel()], [float(x) for x in space.high.ravel()])
    elif isinstance(space, gymnasium.spaces.Discrete):
        action = ("discrete", int(space.n), int(space.start))
    else:
        raise TypeError(f"{env_id}: action space {space} is neither Box nor Discrete")
    return env, action


def reset(env, seed):
    obs, _info = env.reset(seed=seed)
    return obs


def step(env, action):
    obs, reward, terminated, truncated, _info = env.step(action)
    return obs, float(reward), bool(terminated), bool(truncated)


def box_action(values):
    import numpy as np

    return np.asarray(values, dtype=np.float32)


def image(obs, source, env):
    """The current frame as a contiguous uint8 array (H, W, C) or (C, H, W)."""
    import numpy as np

    if source == "render":
        frame = env.render()
        # highway-env renders intermediate frames after a first render(); we do not want them.
        unwrapped = env.unwrapped
        if hasattr(unwrapped, "enable_auto_render"):
            unwrapped.enable_auto_render = False
    else:
        frame = obs
    if frame is None:
        raise RuntimeError("the environment returned no frame (is render_mode='rgb_array' set?)")
    return np.ascontiguousarray(frame, dtype=np.uint8)


def driving_state(env):
    """The ego vehicle's state for Eq. 1: velocity, the lane direction, crash, position."""
    import numpy as np

    u = env.unwrapped
    v = u.vehicle
    lane = u.road.network.get_lane(v.lane_index)
    longitudinal, _ = lane.local_coordinates(v.position)
    heading = lane.heading_at(longitudinal)
    vx, vy = (float(x) for x in v.velocity)
    return [
        vx,
        vy,
        float(np.cos(heading)),
        float(np.sin(heading)),
        1.0 if v.crashed else 0.0,
        float(v.speed),
        float(v.position[0]),
        float(v.position[1]),
    ]


def values(obs):
    """A vector observation as a list of floats."""
    import numpy as np

    return [float(x) for x in np.ravel(obs)]


def flag(env, name):
    """A boolean a simoun wrapper keeps (DrawerWorld's `episode_success`, Atari's
    `life_lost`)."""
    return bool(env.get_wrapper_attr(name))


def close(env):
    env.close()
