"""PyTorch reference of one state-vector SAC update and one act call, for
`cargo xtask bench update --observation state` only.

Written as the CURL / DrQ-v2 / pytorch_sac codebases write SAC: nn.Modules, eager mode,
one Adam per part, on the CPU. The sizes are ours (crates/simoun-nn, simoun-sac's
`state_sac`): twin critics and an actor of 3 linear layers with `--hidden` units and ReLU,
a tanh-squashed Gaussian with CURL's log-std bounds, a learned temperature (init 0.1,
Adam beta1 0.5); critic every update, actor, alpha and the targets (tau 0.01) every second.
The critic's target uses the target critic; the actor loss back-propagates through the
online critic, whose gradients it then drops (as those codebases do).

A "pair" is two updates, one of each kind, so that a median over pairs counts the actor's
share once per two updates; `update` is the median pair's time halved. `act_b1` is one
action from one observation, numpy in and out, under torch.no_grad().

Prints one JSON line of median milliseconds. Install: .venv/bin/pip install -r requirements/bench.txt
"""

import argparse
import json
import math
import os
import statistics
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F


def mlp(d_in, d_out, hidden):
    return nn.Sequential(
        nn.Linear(d_in, hidden), nn.ReLU(),
        nn.Linear(hidden, hidden), nn.ReLU(),
        nn.Linear(hidden, d_out))


class Actor(nn.Module):
    def __init__(self, obs_dim, action_dim, hidden, log_std_min=-10.0, log_std_max=2.0):
        super().__init__()
        self.net = mlp(obs_dim, 2 * action_dim, hidden)
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    def forward(self, obs):
        mu, log_std = self.net(obs).chunk(2, dim=-1)
        log_std = torch.tanh(log_std)
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (log_std + 1)
        noise = torch.randn_like(mu)
        u = mu + noise * log_std.exp()
        log_prob = (-0.5 * noise.pow(2) - log_std).sum(-1, keepdim=True) \
            - 0.5 * math.log(2 * math.pi) * mu.size(-1)
        log_prob = log_prob - (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1, keepdim=True)
        return torch.tanh(mu), torch.tanh(u), log_prob


class Critic(nn.Module):
    def __init__(self, obs_dim, action_dim, hidden):
        super().__init__()
        self.q1 = mlp(obs_dim + action_dim, 1, hidden)
        self.q2 = mlp(obs_dim + action_dim, 1, hidden)

    def forward(self, obs, action):
        x = torch.cat([obs, action], dim=-1)
        return self.q1(x), self.q2(x)


class Sac:
    def __init__(self, obs_dim, action_dim, hidden):
        self.actor = Actor(obs_dim, action_dim, hidden)
        self.critic = Critic(obs_dim, action_dim, hidden)
        self.critic_target = Critic(obs_dim, action_dim, hidden)
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.log_alpha = torch.tensor(math.log(0.1), requires_grad=True)
        self.target_entropy = -action_dim
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=1e-3)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=1e-3)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=1e-4, betas=(0.5, 0.999))
        self.discount, self.tau = 0.99, 0.01

    def update_critic(self, obs, action, reward, next_obs, not_done):
        with torch.no_grad():
            _, next_action, log_prob = self.actor(next_obs)
            tq1, tq2 = self.critic_target(next_obs, next_action)
            v = torch.min(tq1, tq2) - self.log_alpha.exp() * log_prob
            target = reward + not_done * self.discount * v
        q1, q2 = self.critic(obs, action)
        loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        self.critic_opt.zero_grad()
        loss.backward()
        self.critic_opt.step()

    def update_actor_and_alpha(self, obs):
        _, pi, log_prob = self.actor(obs)
        q1, q2 = self.critic(obs, pi)
        alpha = self.log_alpha.exp().detach()
        actor_loss = (alpha * log_prob - torch.min(q1, q2)).mean()
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()
        alpha_loss = (self.log_alpha.exp() * (-log_prob - self.target_entropy).detach()).mean()
        self.alpha_opt.zero_grad()
        alpha_loss.backward()
        self.alpha_opt.step()

    def update_targets(self):
        with torch.no_grad():
            for p, tp in zip(self.critic.parameters(), self.critic_target.parameters()):
                tp.lerp_(p, self.tau)

    def update(self, batch, actor_and_targets):
        obs, action, reward, next_obs, not_done = batch
        self.update_critic(obs, action, reward, next_obs, not_done)
        if actor_and_targets:
            self.update_actor_and_alpha(obs)
            self.update_targets()

    def act(self, obs):
        with torch.no_grad():
            _, action, _ = self.actor(torch.as_tensor(obs).unsqueeze(0))
            return action.squeeze(0).numpy()


def timed(fn, repeats, warm_up=3):
    for _ in range(warm_up):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--obs-dim", type=int, required=True)
    p.add_argument("--action-dim", type=int, required=True)
    p.add_argument("--hidden", type=int, default=1024)
    p.add_argument("--batch", type=int, default=128)
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--capacity", type=int, default=10_000)
    args = p.parse_args()
    threads = os.cpu_count()
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    agent = Sac(args.obs_dim, args.action_dim, args.hidden)
    # A replay of state vectors as those codebases keep it: numpy arrays, sampled by index
    # and turned into tensors per batch.
    rng = np.random.default_rng(0)
    replay = [
        rng.standard_normal((args.capacity, args.obs_dim), dtype=np.float32),
        rng.uniform(-1, 1, (args.capacity, args.action_dim)).astype(np.float32),
        rng.standard_normal((args.capacity, 1), dtype=np.float32),
        rng.standard_normal((args.capacity, args.obs_dim), dtype=np.float32),
        np.ones((args.capacity, 1), dtype=np.float32),
    ]

    def sample():
        idx = rng.integers(0, args.capacity, args.batch)
        return [torch.as_tensor(a[idx]) for a in replay]

    def pair():
        agent.update(sample(), False)
        agent.update(sample(), True)

    out = {"torch": torch.__version__, "threads": threads}
    out["update"] = timed(pair, args.repeats) / 2
    obs = rng.standard_normal(args.obs_dim, dtype=np.float32)
    out["act_b1"] = timed(lambda: agent.act(obs), 20 * args.repeats, warm_up=20)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
