"""Atari-100k steps per second from plain Python, the reference for
`cargo xtask bench env --task atari-breakout` (or any atari-GAME).

Usage: atari_env_steps.py KWARGS_JSON STEPS REPEATS
KWARGS_JSON is the exact kwargs simoun's Atari env is made with (it passes them): the same
ALE game and AtariPreprocessing. Each agent step takes one random action, reads the
life-loss flag and lays the frame out as RGB channel-first, as simoun does, and keeps a
stack of 4 frames. Prints one JSON line: {"steps_per_s": [...]}.
"""
import collections
import json
import os
import sys
import time

# The env's definition is simoun's (ALE plus the protocol's preprocessing): import it from
# the source tree.
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "crates", "simoun-envs", "src", "gym"))

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import atari  # noqa: E402,F401  (registers simoun/Atari-v0)


def main():
    kwargs, steps, repeats = sys.argv[1:4]
    steps, repeats = int(steps), int(repeats)
    env = gymnasium.make("simoun/Atari-v0", **json.loads(kwargs))
    n = env.action_space.n
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    stack = collections.deque([obs] * 4, maxlen=4)
    rates = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        for _ in range(steps):
            obs, _, terminated, truncated, _ = env.step(int(rng.integers(n)))
            env.get_wrapper_attr("life_lost")
            stack.append(obs)
            frames = np.stack([np.repeat(f[None], 3, axis=0) for f in stack])
            assert frames.shape[:2] == (4, 3)
            if terminated or truncated:
                obs, _ = env.reset()
                stack.extend([obs] * 4)
        rates.append(steps / (time.perf_counter() - start))
    print(json.dumps({"steps_per_s": rates[1:]}))


if __name__ == "__main__":
    main()
