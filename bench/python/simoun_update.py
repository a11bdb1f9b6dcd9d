"""PyTorch reference of one Simoun update, for `cargo xtask bench update` only.

Written the way the CURL / DrQ-v2 codebases write an agent: nn.Modules, one optimiser per
parameter group, eager mode, CPU. It mirrors crates/simoun-{nn,losses,sac} layer for layer
(dual-path encoder of Fig. A1 with the structural module of Eq. 4-6 at full resolution, or
the earlier gated reconstruction with --interaction gated-r1, concat fusion, twin critic and
actor with 1024 hidden units, L_tran, L_con on augmented views, L_re, Eq. 13's consistency
curiosity on the clean next stack, random conv augmentation) so both sides do the same
arithmetic on the same batch shapes.

Prints one JSON line: median milliseconds per part (`encoder`, `update_b<B>`).
Install: .venv/bin/pip install -r requirements/bench.txt
"""

import argparse
import json
import math
import os
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


def conv_trunk(c_in, later_stride=1):
    layers = [nn.Conv2d(c_in, 32, 3, stride=2), nn.ReLU()]
    for _ in range(3):
        layers += [nn.Conv2d(32, 32, 3, stride=later_stride), nn.ReLU()]
    return nn.Sequential(*layers)


def trunk_out(size):
    size = (size - 3) // 2 + 1
    for _ in range(3):
        size = size - 2
    return size


class Head(nn.Module):
    def __init__(self, d_in, d_out=50):
        super().__init__()
        self.fc = nn.Linear(d_in, d_out)
        self.ln = nn.LayerNorm(d_out)

    def forward(self, m):
        return torch.tanh(self.ln(self.fc(m.flatten(1))))


class Structural(nn.Module):
    """The paper's structural interactive module (Eq. 4-6) at full resolution: 1x1 convs
    keeping c channels, X = softmax(softmax(Q^T K_{t-2}) + softmax(Q^T K_t)) over positions,
    X^m = X . V^m, X^a = X . V^a, F <- F + beta X."""

    reads_motion = False

    def __init__(self, c=32):
        super().__init__()
        self.query, self.key = nn.Conv2d(c, c, 1), nn.Conv2d(c, c, 1)
        self.motion_value, self.appearance_value = nn.Conv2d(c, c, 1), nn.Conv2d(c, c, 1)
        self.beta = nn.Parameter(torch.zeros(1))

    def masks(self, maps, values):
        q = self.query(maps[:, -2]).flatten(2).transpose(1, 2)
        x = 0
        for j in (0, 2):
            x = x + torch.softmax(q @ self.key(maps[:, j]).flatten(2), dim=2)
        x = torch.softmax(x, dim=2)
        return (values.flatten(2) @ x.transpose(1, 2)).reshape(values.shape)

    def forward(self, motion, maps):
        current, c = maps[:, -1], maps.shape[2]
        values = torch.cat([self.motion_value(motion), self.appearance_value(current)], 1)
        m = self.masks(maps, values)
        return motion + self.beta * m[:, :c], current + self.beta * m[:, c:]

    def appearance(self, motion, maps):
        current = maps[:, -1]
        return current + self.beta * self.masks(maps, self.appearance_value(current))


class GatedR1(nn.Module):
    """The earlier reconstruction: inter-frame attention (keys pooled to about 7x7) and
    spatial gating, scaled by beta."""

    reads_motion = True

    def __init__(self, c=32, d=16, pool_to=7):
        super().__init__()
        self.query, self.key = nn.Conv2d(c, d, 1), nn.Conv2d(c, d, 1)
        self.motion_out, self.gate = nn.Conv2d(c, c, 1), nn.Conv2d(c, 1, 1)
        self.beta = nn.Parameter(torch.zeros(1))
        self.d, self.pool_to = d, pool_to

    def forward(self, motion, maps):
        previous, current = maps[:, -2], maps[:, -1]
        b, c, h, w = current.shape
        k = max(h // self.pool_to, 1)
        pooled = F.avg_pool2d(previous, k) if k > 1 else previous
        q = self.query(current).flatten(2).transpose(1, 2)
        key = self.key(pooled).flatten(2)
        scores = torch.softmax(q @ key / math.sqrt(self.d), dim=2)
        attended = (pooled.flatten(2) @ scores.transpose(1, 2)).reshape(b, c, h, w)
        new_motion = motion + self.motion_out(current - attended) * self.beta
        return new_motion, self.appearance(motion, maps)

    def appearance(self, motion, maps):
        current = maps[:, -1]
        return current + current * torch.sigmoid(self.gate(motion)) * self.beta


MODULES = {"structural": (Structural, 3), "gated-r1": (GatedR1, 2)}


class DualPathEncoder(nn.Module):
    def __init__(self, frames, size, interaction):
        super().__init__()
        self.motion_trunk = conv_trunk(3 * (frames - 1))
        self.appearance_trunk = conv_trunk(3)
        module, self.frames_read = MODULES[interaction]
        self.interaction = module()
        d = 32 * trunk_out(size) ** 2
        self.motion_head, self.appearance_head = Head(d), Head(d)

    def motion(self, obs):
        b, k, c, h, w = obs.shape
        return self.motion_trunk((obs[:, 1:] - obs[:, :-1]).reshape(b, (k - 1) * c, h, w))

    def maps(self, frames):
        b, n, c, h, w = frames.shape
        maps = self.appearance_trunk(frames.reshape(b * n, c, h, w))
        return maps.reshape(b, n, *maps.shape[1:])

    def forward(self, obs, with_frames=False):
        """State and features of clean frames; with the per-frame appearance features."""
        n = obs.shape[1] if with_frames else self.frames_read
        maps = self.maps(obs[:, -n:])
        motion, appearance = self.interaction(self.motion(obs), maps[:, -self.frames_read:])
        f_m, f_a = self.motion_head(motion), self.appearance_head(appearance)
        frames = None
        if with_frames:
            b = maps.shape[0]
            frames = self.appearance_head(maps.transpose(0, 1).flatten(0, 1)).reshape(n, b, -1)
        return torch.cat([f_m, f_a], 1), f_m, f_a, frames

    def appearance(self, obs, view):
        """f^a_t of an augmented view (L_con); the motion map from the clean frames."""
        motion = self.motion(obs) if self.interaction.reads_motion else None
        maps = self.maps(view[:, -self.frames_read:])
        return self.appearance_head(self.interaction.appearance(motion, maps))


def mlp(d_in, d_out, hidden=1024):
    return nn.Sequential(
        nn.Linear(d_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
        nn.Linear(hidden, d_out))


def latent_model(d_in, d_out, hidden):
    return nn.Sequential(nn.Linear(d_in, hidden), nn.LayerNorm(hidden), nn.ReLU(),
                         nn.Linear(hidden, d_out))


class Actor(nn.Module):
    def __init__(self, d_state, action_dim, log_std_min=-10.0, log_std_max=2.0):
        super().__init__()
        self.net = mlp(d_state, 2 * action_dim)
        self.lo, self.hi = log_std_min, log_std_max

    def forward(self, s):
        mean, log_std = self.net(s).chunk(2, dim=-1)
        log_std = self.lo + 0.5 * (self.hi - self.lo) * (torch.tanh(log_std) + 1)
        eps = torch.randn_like(mean)
        u = mean + log_std.exp() * eps
        log_prob = (-0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1, True)
        log_prob -= (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1, True)
        return torch.tanh(u), log_prob


class Critic(nn.Module):
    def __init__(self, d_state, action_dim):
        super().__init__()
        self.q1, self.q2 = mlp(d_state + action_dim, 1), mlp(d_state + action_dim, 1)

    def forward(self, s, a):
        x = torch.cat([s, a], 1)
        return self.q1(x), self.q2(x)


class SimounAgent:
    def __init__(self, frames, size, action_dim, interaction):
        self.encoder = DualPathEncoder(frames, size, interaction)
        self.encoder_target = DualPathEncoder(frames, size, interaction)
        self.encoder_target.load_state_dict(self.encoder.state_dict())
        self.critic, self.critic_target = Critic(100, action_dim), Critic(100, action_dim)
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.actor = Actor(100, action_dim)
        self.log_alpha = torch.tensor(math.log(0.1), requires_grad=True)
        self.transition = latent_model(50 + action_dim, 50, 512)
        self.reward = latent_model(100 + action_dim, 1, 512)
        self.W = nn.Parameter(torch.rand(50, 50))
        self.action_dim = action_dim
        self.r_e_max, self.r_i_max = 0.0, 0.0
        aux = list(self.transition.parameters()) + list(self.reward.parameters()) + [self.W]
        self.critic_opt = torch.optim.Adam(
            list(self.critic.parameters()) + list(self.encoder.parameters()), lr=1e-3)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=1e-3)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=1e-4, betas=(0.5, 0.999))
        self.aux_opt = torch.optim.Adam(aux, lr=1e-3)

    @staticmethod
    def random_conv(x):
        b, k, c, h, w = x.shape
        weight = torch.randn(c, c, 3, 3) * math.sqrt(2.0 / (2 * c * 9))
        return F.conv2d(x.reshape(b * k, c, h, w), weight, padding=1).reshape(b, k, c, h, w)

    def curiosity(self, f_m, frames, reward, step):
        """Eq. 13 on the next stack's features, with the running maxima."""
        change = sum((frames[i] - frames[i - 1]).abs() for i in range(1, len(frames)))
        d = (f_m.abs() - change).norm(dim=1, keepdim=True)
        self.r_e_max = max(self.r_e_max, reward.abs().max().item())
        self.r_i_max = max(self.r_i_max, d.max().item())
        ratio = self.r_e_max / self.r_i_max if self.r_i_max > 0 else 0.0
        return 0.2 * math.exp(-2e-5 * step) * d * ratio

    def update(self, obs_u8, next_obs_u8, action, reward, not_done, step=10_000):
        obs, next_obs = obs_u8.float() / 255.0, next_obs_u8.float() / 255.0
        # Augmented views for L_con only; everything else reads the clean frames.
        query_view, key_view = self.random_conv(obs), self.random_conv(obs)
        state, f_m, f_a, _ = self.encoder(obs)
        with torch.no_grad():
            next_state_t, next_m_t, _, _ = self.encoder_target(next_obs)
            next_state, next_m, _, frames = self.encoder(next_obs, with_frames=True)
            keys = self.encoder_target.appearance(obs, key_view)
            bonus = self.curiosity(next_m, frames, reward, step)
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            next_a, next_logp = self.actor(next_state)
            tq1, tq2 = self.critic_target(next_state_t, next_a)
            target_q = reward + bonus + not_done * 0.99 * (torch.min(tq1, tq2) - alpha * next_logp)
        q1, q2 = self.critic(state, action)
        loss = F.mse_loss(q1, target_q) + F.mse_loss(q2, target_q)
        loss = loss + F.mse_loss(self.transition(torch.cat([f_m, action], 1)), next_m_t)
        queries = self.encoder.appearance(obs, query_view)
        logits = queries @ (self.W @ keys.T)
        logits = logits - logits.max(1, keepdim=True)[0].detach()
        loss = loss + F.cross_entropy(logits, torch.arange(logits.shape[0]))
        loss = loss + F.mse_loss(self.reward(torch.cat([state, action], 1)), reward)
        self.critic_opt.zero_grad()
        self.aux_opt.zero_grad()
        loss.backward()
        self.critic_opt.step()
        self.aux_opt.step()
        # Actor and temperature on the detached state.
        s = state.detach()
        a, logp = self.actor(s)
        q1, q2 = self.critic(s, a)
        actor_loss = (alpha * logp - torch.min(q1, q2)).mean()
        alpha_loss = (self.log_alpha.exp() * (-logp - (-self.action_dim)).detach()).mean()
        self.actor_opt.zero_grad()
        self.alpha_opt.zero_grad()
        (actor_loss + alpha_loss).backward()
        self.actor_opt.step()
        self.alpha_opt.step()
        with torch.no_grad():
            for p, tp in zip(self.critic.parameters(), self.critic_target.parameters()):
                tp.lerp_(p, 0.01)
            for p, tp in zip(self.encoder.parameters(), self.encoder_target.parameters()):
                tp.lerp_(p, 0.05)


def sync():
    """Waits for queued GPU work (a no-op on the CPU)."""
    if torch.cuda.is_available() and torch.get_default_device().type == "cuda":
        torch.cuda.synchronize()


def timed(fn, repeats, warm_up=2):
    for _ in range(warm_up):
        fn()
    sync()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        sync()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--size", type=int, default=84)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--encoder-batch", type=int, default=128)
    p.add_argument("--batches", type=int, nargs="*", default=[128, 64])
    p.add_argument("--device", default="cpu", help="cpu or cuda (the same GPU as ours)")
    p.add_argument("--interaction", default="structural", choices=sorted(MODULES))
    args = p.parse_args()
    torch.set_default_device(args.device)
    threads = os.cpu_count()
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    out = {"torch": torch.__version__, "threads": threads, "device": args.device,
           "interaction": args.interaction}

    # The encoder step of platform.md: 4 convs, FC 50, LayerNorm, tanh; fwd + bwd + Adam.
    trunk, head = conv_trunk(9), Head(32 * trunk_out(args.size) ** 2)
    opt = torch.optim.Adam(list(trunk.parameters()) + list(head.parameters()), lr=1e-3)
    x = torch.rand(args.encoder_batch, 9, args.size, args.size)

    def encoder_step():
        opt.zero_grad()
        head(trunk(x)).pow(2).mean().backward()
        opt.step()

    out["encoder"] = timed(encoder_step, args.repeats)

    for b in args.batches:
        agent = SimounAgent(3, args.size, 1, args.interaction)
        obs = torch.randint(0, 256, (b, 3, 3, args.size, args.size), dtype=torch.uint8)
        next_obs = torch.randint(0, 256, (b, 3, 3, args.size, args.size), dtype=torch.uint8)
        action, reward, not_done = torch.rand(b, 1) * 2 - 1, torch.rand(b, 1), torch.ones(b, 1)
        out[f"update_b{b}"] = timed(
            lambda: agent.update(obs, next_obs, action, reward, not_done), args.repeats)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
