"""highway-env pixel steps per second from plain Python, the reference for
`cargo xtask bench env --task driving`.

Usage: driving_env_steps.py KWARGS_JSON ACTION_REPEAT STEPS REPEATS DT
KWARGS_JSON is the exact `gymnasium.make` kwargs simoun's driving task uses (it passes
them). Each agent step applies one random action ACTION_REPEAT times, computes Eq. 1 from
the ego vehicle after every env step, and renders one frame, as simoun does. Prints one
JSON line: {"steps_per_s": [...]}.
"""
import json
import os
import sys
import time

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import gymnasium  # noqa: E402
import highway_env  # noqa: E402,F401
import numpy as np  # noqa: E402


def eq1(env, steer, dt):
    u = env.unwrapped
    v = u.vehicle
    lane = u.road.network.get_lane(v.lane_index)
    heading = lane.heading_at(lane.local_coordinates(v.position)[0])
    progress = float(np.dot(v.velocity, [np.cos(heading), np.sin(heading)])) * dt
    return progress - (1e-4 * 1500.0 * v.speed if v.crashed else 0.0) - abs(steer)


def main():
    kwargs, repeat, steps, repeats, dt = sys.argv[1:6]
    repeat, steps, repeats, dt = int(repeat), int(steps), int(repeats), float(dt)
    env = gymnasium.make("highway-fast-v0", **json.loads(kwargs))
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    rates = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        for _ in range(steps):
            action = rng.uniform(-1, 1, size=2).astype(np.float32)
            done = False
            for _ in range(repeat):
                _, _, terminated, truncated, _ = env.step(action)
                eq1(env, action[1], dt)
                if terminated or truncated:
                    done = True
                    break
            frame = np.ascontiguousarray(env.render().transpose(2, 0, 1))
            env.unwrapped.enable_auto_render = False
            assert frame.shape == (3, 84, 252)
            if done:
                env.reset()
        rates.append(steps / (time.perf_counter() - start))
    print(json.dumps({"steps_per_s": rates[1:]}))


if __name__ == "__main__":
    main()
