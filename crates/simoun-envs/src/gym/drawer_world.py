"""DrawerWorld on Meta-World (loaded by simoun-envs through pyo3 as `simoun_drawer_world`).

Registers `simoun/DrawerWorld-v0`: one Meta-World drawer task rendered from a fixed camera,
with the table's texture replaced, the drawer's position drawn from the reset seed and
whether the drawer reached its goal (`info["success"]`) kept for the episode.
"""

import os

import gymnasium
import numpy as np

# Meta-World names the textures' files; `grid` is drawn here.
PACKAGE_TEXTURES = {"metal": "metal.png", "wood": "wood.png", "fabric": "navy_blue.png"}
TASKS = {"drawer-open": "drawer-open-v3", "drawer-close": "drawer-close-v3"}


def _patch_mocap_welds(sawyer_xyz_env, mujoco):
    """Meta-World 3.1.1 writes 11-wide weld rows; MuJoCo >= 3.4 has 12 (a torque scale
    entry moved in). Writes Meta-World's row into however many entries the model has."""

    def reset_mocap_welds(self):
        model = self.model
        if model.nmocap > 0 and model.eq_data is not None:
            for i in range(model.eq_data.shape[0]):
                if model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
                    row = np.zeros(model.eq_data.shape[1])
                    row[6] = -1.0  # the relative quaternion (-1, 0, 0, 0)
                    row[10] = 5.0  # Meta-World's solref-like weld parameter
                    model.eq_data[i] = row

    sawyer_xyz_env.SawyerMocapBase.reset_mocap_welds = reset_mocap_welds


def grid_texture(size):
    """The training texture: mid-grey tiles with light lines every size/8 pixels."""
    y, x = np.mgrid[0:size, 0:size]
    cell = max(size // 8, 2)
    line = max(size // 128, 2)
    on_line = ((y % cell) < line) | ((x % cell) < line)
    grey = np.where(on_line, 215, 95).astype(np.uint8)
    return np.repeat(grey[:, :, None], 3, axis=2)


def texture_image(name, path, size):
    """The `size x size` RGB image of texture `name` (or of the file `path`)."""
    import imageio.v2 as imageio
    import metaworld

    if path is None and name == "grid":
        return grid_texture(size)
    if path is None:
        folder = os.path.join(os.path.dirname(metaworld.__file__), "assets", "textures")
        path = os.path.join(folder, PACKAGE_TEXTURES[name])
    image = np.asarray(imageio.imread(path))
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    image = image[:, :, :3].astype(np.uint8)
    # Nearest-neighbour resampling onto the model's texture size.
    rows = (np.arange(size) * image.shape[0]) // size
    cols = (np.arange(size) * image.shape[1]) // size
    return np.ascontiguousarray(image[rows][:, cols])


class DrawerWorld(gymnasium.Wrapper):
    """A Meta-World drawer task with a chosen table texture and seeded resets."""

    def __init__(
        self, task, texture="grid", texture_path=None, camera="corner", width=84, height=84, quality="metaworld"
    ):
        import metaworld
        import metaworld.sawyer_xyz_env as sawyer_xyz_env
        import mujoco

        if task not in TASKS:
            raise ValueError(f"unknown drawer task `{task}`; known: {', '.join(TASKS)}")
        if texture_path is None and texture != "grid" and texture not in PACKAGE_TEXTURES:
            raise ValueError(f"unknown texture `{texture}`; known: grid, {', '.join(PACKAGE_TEXTURES)}")
        if quality not in ("metaworld", "fast"):
            raise ValueError(f"unknown render quality `{quality}`; known: metaworld, fast")
        _patch_mocap_welds(sawyer_xyz_env, mujoco)
        env_name = TASKS[task]
        env = metaworld.env_dict.ALL_V3_ENVIRONMENTS[env_name](
            render_mode="rgb_array", camera_name=camera, width=width, height=height
        )
        # One of MT1's tasks sets the goal; then each reset draws the drawer's position
        # from the env's generator, which `reset(seed)` seeds.
        env.set_task(metaworld.MT1(env_name, seed=0).train_tasks[0])
        env._freeze_rand_vec = False
        env.seeded_rand_vec = True
        model = env.model
        tex = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXTURE, "T_table")
        if tex < 0:
            raise RuntimeError(f"{env_name} has no T_table texture to replace")
        width_t, height_t, channels = (int(model.tex_width[tex]), int(model.tex_height[tex]), int(model.tex_nchannel[tex]))
        if width_t != height_t or channels != 3:
            raise RuntimeError(f"T_table is {width_t}x{height_t}x{channels}, expected a square RGB texture")
        image = texture_image(texture, texture_path, width_t)
        start = int(model.tex_adr[tex])
        # Written before the first render: the renderer uploads the textures it finds.
        model.tex_data[start : start + image.size] = image.reshape(-1)
        if quality == "fast":
            # No shadow maps (three lights at 4096^2), mirrors or multisampling: about 10x
            # cheaper on a software renderer, and visibly flatter frames.
            model.vis.quality.shadowsize = 0
            model.vis.quality.offsamples = 0
            model.mat_reflectance[:] = 0.0
        super().__init__(env)
        self.turn_frames = camera == "corner"
        self.max_path_length = env.max_path_length
        self.episode_success = False

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.env.unwrapped.seed(int(seed) % (2**32))
        obs, info = self.env.reset()
        self.episode_success = False
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.episode_success = self.episode_success or bool(info.get("success", 0.0))
        return obs, reward, terminated, truncated, info

    def render(self):
        frame = self.env.render()
        # The `corner` camera's up axis points down in Meta-World's model: turning its
        # frames half round gives the upright view of Meta-World's own figures.
        if self.turn_frames:
            frame = np.rot90(frame, 2)
        return np.ascontiguousarray(frame)


gymnasium.register("simoun/DrawerWorld-v0", entry_point=DrawerWorld, disable_env_checker=True)
