"""Atari-100k games (loaded by simoun-envs through pyo3 as `simoun_atari`).

Registers `simoun/Atari-v0`: an ALE game (ale-py, ROMs bundled) under the Atari-100k
protocol: no sticky actions, the minimal action set, up to 30 no-op actions at reset, 4
frames per agent step max-pooled over the last two, 84x84 grey (gymnasium's
AtariPreprocessing), and whether the step lost a life, kept for the agent's bootstrapping.
"""

import gymnasium


class Atari(gymnasium.Wrapper):
    """One ALE game with the Atari-100k preprocessing and a life-loss flag per step."""

    def __init__(self, game, frame_skip=4, noop_max=30, screen_size=84, sticky_actions=0.0, full_action_space=False):
        import ale_py

        gymnasium.register_envs(ale_py)
        env = gymnasium.make(
            f"ALE/{game}-v5",
            frameskip=1,
            repeat_action_probability=float(sticky_actions),
            full_action_space=bool(full_action_space),
            max_episode_steps=None,
        )
        env = gymnasium.wrappers.AtariPreprocessing(
            env,
            noop_max=int(noop_max),
            frame_skip=int(frame_skip),
            screen_size=int(screen_size),
            terminal_on_life_loss=False,
            grayscale_obs=True,
            scale_obs=False,
        )
        super().__init__(env)
        self.lives = 0
        self.life_lost = False

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.lives = int(info.get("lives", 0))
        self.life_lost = False
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        lives = int(info.get("lives", 0))
        self.life_lost = lives < self.lives
        self.lives = lives
        return obs, reward, terminated, truncated, info


gymnasium.register("simoun/Atari-v0", entry_point=Atari, disable_env_checker=True)
