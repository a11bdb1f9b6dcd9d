"""DrawerWorld pixel steps per second from plain Python, the reference for
`cargo xtask bench env --task drawer-open` (or drawer-close).

Usage: drawer_env_steps.py KWARGS_JSON ACTION_REPEAT STEPS REPEATS
KWARGS_JSON is the exact `gymnasium.make("simoun/DrawerWorld-v0", ...)` kwargs simoun
uses (it passes them): the same Meta-World env, texture and camera. Each agent step applies
one random action ACTION_REPEAT times, reads the success flag after every env step, and
renders one frame laid out channel-first, as simoun does. Prints one JSON line:
{"steps_per_s": [...]}.
"""
import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")
# The env's definition is simoun's (Meta-World plus the texture and seeding): import it
# from the source tree.
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "crates", "simoun-envs", "src", "gym"))

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import drawer_world  # noqa: E402,F401  (registers simoun/DrawerWorld-v0)


def main():
    kwargs, repeat, steps, repeats = sys.argv[1:5]
    repeat, steps, repeats = int(repeat), int(steps), int(repeats)
    kwargs = json.loads(kwargs)
    env = gymnasium.make("simoun/DrawerWorld-v0", **kwargs)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t = 0
    rates = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        for _ in range(steps):
            action = rng.uniform(-1, 1, size=4).astype(np.float32)
            done = False
            for _ in range(repeat):
                _, _, terminated, truncated, _ = env.step(action)
                env.get_wrapper_attr("episode_success")
                t += 1
                if terminated or truncated or t >= 500:
                    done = True
                    break
            frame = np.ascontiguousarray(env.render().transpose(2, 0, 1))
            assert frame.shape == (3, kwargs["height"], kwargs["width"])
            if done:
                env.reset()
                t = 0
        rates.append(steps / (time.perf_counter() - start))
    print(json.dumps({"steps_per_s": rates[1:]}))


if __name__ == "__main__":
    main()
