"""dm_control pixel-env steps per second, the reference for `cargo xtask bench env`.

Usage: dmc_env_steps.py TASK ACTION_REPEAT RENDER_SIZE FRAME_SIZE STEPS REPEATS
Each agent step applies one random action ACTION_REPEAT times, then renders camera 0 at
RENDER_SIZE and center-crops to FRAME_SIZE, as a CURL/DrQ pixel wrapper does. Prints one
JSON line: {"steps_per_s": [...]} (one value per repetition).
"""
import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from dm_control import suite  # noqa: E402

DOMAINS = {
    "cartpole-swingup": ("cartpole", "swingup"),
    "reacher-easy": ("reacher", "easy"),
    "cheetah-run": ("cheetah", "run"),
    "walker-walk": ("walker", "walk"),
    "finger-spin": ("finger", "spin"),
    "ball-in-cup-catch": ("ball_in_cup", "catch"),
}


def main():
    task, repeat, render, frame, steps, repeats = sys.argv[1:7]
    repeat, render, frame, steps, repeats = map(int, (repeat, render, frame, steps, repeats))
    domain, name = DOMAINS[task]
    env = suite.load(domain, name, task_kwargs={"random": 0})
    spec = env.action_spec()
    rng = np.random.default_rng(0)
    top = (render - frame) // 2
    rates = []
    env.reset()
    for _ in range(repeats + 1):
        start = time.perf_counter()
        for _ in range(steps):
            a = rng.uniform(spec.minimum, spec.maximum).astype(np.float32)
            for _ in range(repeat):
                ts = env.step(a)
                if ts.last():
                    break
            img = env.physics.render(height=render, width=render, camera_id=0)
            _ = np.ascontiguousarray(img[top:top + frame, top:top + frame].transpose(2, 0, 1))
            if ts.last():
                env.reset()
        rates.append(steps / (time.perf_counter() - start))
    print(json.dumps({"steps_per_s": rates[1:]}))


if __name__ == "__main__":
    main()
