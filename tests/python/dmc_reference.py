"""dm_control reference data for simoun's parity tests (tests/dmc_parity.rs).

Usage:
  dmc_reference.py rollout TASK SEED ACTIONS.f32 FRAME_EVERY OUT_DIR
      Resets TASK with SEED, writes the integration state and model geom positions, steps
      through the actions (float32, row-major [steps, action_dim]), and writes rewards,
      discounts, step types and 100x100 renders of camera 0 every FRAME_EVERY steps.
  dmc_reference.py resets TASK FIRST_SEED COUNT OUT_DIR
      Resets TASK for COUNT consecutive seeds and writes each initial qpos+qvel+geom_pos.
Outputs are JSON (floats round-trip exactly) and raw uint8 frames.
"""
import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from dm_control import suite  # noqa: E402

TASKS = {
    "cartpole-swingup": ("cartpole", "swingup"),
    "reacher-easy": ("reacher", "easy"),
    "cheetah-run": ("cheetah", "run"),
    "walker-walk": ("walker", "walk"),
    "finger-spin": ("finger", "spin"),
    "ball-in-cup-catch": ("ball_in_cup", "catch"),
}


def load(task, seed):
    domain, name = TASKS[task]
    return suite.load(domain, name, task_kwargs={"random": seed})


def integration_state(physics):
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(physics.model.ptr, spec))
    mujoco.mj_getState(physics.model.ptr, physics.data.ptr, state, spec)
    return state


def rollout(task, seed, actions_path, frame_every, out_dir):
    env = load(task, seed)
    env.reset()
    physics = env.physics
    dim = env.action_spec().shape[0]
    actions = np.fromfile(actions_path, dtype=np.float32).reshape(-1, dim)
    out = {
        "state": integration_state(physics).tolist(),
        "geom_pos": physics.model.geom_pos.ravel().tolist(),
        "step_limit": float(env._step_limit),
        "n_sub_steps": int(env._n_sub_steps),
        "rewards": [],
        "discounts": [],
        "last": [],
        "frame_steps": [],
        "qpos": [],
    }
    frames = []

    def grab(step):
        frames.append(physics.render(height=100, width=100, camera_id=0))
        out["frame_steps"].append(step)

    grab(0)
    for i, a in enumerate(actions):
        ts = env.step(a)
        out["rewards"].append(float(ts.reward))
        out["discounts"].append(float(ts.discount))
        out["last"].append(bool(ts.last()))
        out["qpos"].append(physics.data.qpos.tolist())
        if (i + 1) % frame_every == 0:
            grab(i + 1)
    np.stack(frames).astype(np.uint8).tofile(os.path.join(out_dir, "frames.u8"))
    with open(os.path.join(out_dir, "rollout.json"), "w") as f:
        json.dump(out, f)


def resets(task, first_seed, count, out_dir):
    rows = []
    for seed in range(first_seed, first_seed + count):
        env = load(task, seed)
        env.reset()
        p = env.physics
        rows.append(np.concatenate([p.data.qpos, p.data.qvel, p.model.geom_pos.ravel()]).tolist())
    with open(os.path.join(out_dir, "resets.json"), "w") as f:
        json.dump(rows, f)


if __name__ == "__main__":
    cmd = sys.argv[1]
    if cmd == "rollout":
        rollout(sys.argv[2], int(sys.argv[3]), sys.argv[4], int(sys.argv[5]), sys.argv[6])
    elif cmd == "resets":
        resets(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5])
    else:
        sys.exit(f"unknown command {cmd!r}")
