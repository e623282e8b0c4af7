"""A compact batched PPO in torch on the vector ``DDHLSResidual-v2``, timed against stable-baselines3's PPO.

    python experiments/lean_ppo.py [--rounds 3] [--steps 96000] [--parts speed,update,collect,train]
                                   [--out /tmp/lean/runs] [--seeds 0] [--timesteps 400000]

:class:`LeanPPO` is sb3's PPO with ``MlpPolicy`` under ``VecNormalize``, as ``ddhls-gym train`` sets them up
with the settings of :data:`SETTINGS`, written directly on the Gymnasium vector env
(``AutoresetMode.SAME_STEP``): separate actor and critic MLPs, a state-independent log-std, the last actor
layer zero-initialised, observation and reward normalisation with sb3's ``RunningMeanStd``, actions clipped
to the bounds before the env step, truncated episodes bootstrapped with ``gamma * V(final observation)``
added to the normalised reward, GAE, per-minibatch advantage normalisation, the clipped surrogate, the
unclipped value loss with ``vf_coef``, Adam with ``eps=1e-5`` and one gradient-norm clip over all
parameters. What differs is where the work is done, not what is computed:

- the critic runs once per rollout on all its observations (and on the final observations to bootstrap)
  instead of once per vector step: its parameters do not change while the rollout is collected;
- the gradients come from a hand-written backward pass (:meth:`LeanPPO.gradients`, checked against autograd
  on :meth:`LeanPPO.loss`), on 1 000 rows of the minibatch at a time so that the activations stay in cache;
- the first layers of actor and critic run as one matrix product of the concatenated weights;
- ``tanh`` is numpy's: torch's CPU ``tanh`` is several times slower here;
- Adam is torch's fused implementation (the same update).

``main`` prints (a) training env-steps/s of sb3 and of the lean trainer, alternating, with the median of
the paired ratios; (b) the update alone (samples per second per epoch, FLOPs per sample, GFLOP/s) and the
collection alone (µs per vector step, 64 and 256 envs); (c) with ``train`` in ``--parts``, trains seeds
and writes model directories that ``ResidualPolicy.load`` and ``docs/examples/validation_ratios.py`` read.
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.running_mean_std import RunningMeanStd

ENV_ID = "ddhls_gym/DDHLSResidual-v2"
HIDDEN = 64
#: The PPO settings compared (``agents/configs/ppo.yaml`` with 64 envs x 125 steps, minibatch 4000, 5 epochs),
#: fixed here so that the comparison does not follow edits of the shipped file.
SETTINGS: dict[str, Any] = {
    "algo": "ppo", "name": "ppo", "env_id": ENV_ID,
    "env_kwargs": {"task": "random", "episode_s": 1.0, "residual_scale": 0.01, "info_level": "minimal",
                   "observe_bias_speed": True, "residual_action": "harmonic_phased"},
    "randomize": "default", "n_envs": 64, "normalize": {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0},
    "policy": "MlpPolicy", "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.0, "activation_fn": "tanh"},
    "hyperparams": {"n_steps": 125, "batch_size": 4000, "n_epochs": 5, "learning_rate": 3.0e-4, "gamma": 0.995,
                    "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.0, "max_grad_norm": 0.5},
    "eval": {"freq": 20000, "checkpoint_freq": 50000},
}


class _Tanh(torch.autograd.Function):
    """``tanh`` evaluated by numpy on the tensor's memory; gradient ``g * (1 - y**2)``."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor) -> torch.Tensor:
        y = torch.from_numpy(np.tanh(x.detach().contiguous().numpy()))
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> torch.Tensor:
        (y,) = ctx.saved_tensors
        return grad * (1.0 - y * y)


tanh = _Tanh.apply


def _linear(n_in: int, n_out: int, gain: float) -> tuple[torch.Tensor, torch.Tensor]:
    """sb3's ``ActorCriticPolicy`` initialisation: orthogonal weight of ``gain``, zero bias."""
    w = torch.empty(n_out, n_in)
    torch.nn.init.orthogonal_(w, gain=gain)
    return w.requires_grad_(), torch.zeros(n_out, requires_grad=True)


class LeanPPO:
    """sb3's PPO (``MlpPolicy``, ``VecNormalize``) on a vector env in ``SAME_STEP`` autoreset mode.

    Parameters
    ----------
    venv : gymnasium.vector.VectorEnv
        Observations and actions are flat boxes; ``info["final_obs"]`` holds an ended episode's last one.
    hp : dict
        ``n_steps``, ``batch_size``, ``n_epochs``, ``learning_rate``, ``gamma``, ``gae_lambda``,
        ``clip_range``, ``max_grad_norm`` and optionally ``vf_coef`` (0.5), ``log_std_init`` (0.0),
        ``clip_obs`` (10.0), ``clip_reward`` (10.0); ``ent_coef`` must be 0.
    seed : int
        Seeds torch (weights, action noise, minibatch order) and the env (sub-env i: ``seed + i``).
    """

    def __init__(self, venv: Any, hp: dict[str, Any], seed: int = 0) -> None:
        if float(hp.get("ent_coef", 0.0)) != 0.0:
            raise ValueError("LeanPPO implements ent_coef = 0 only")
        torch.manual_seed(seed)
        self.venv, self.hp = venv, hp
        self.n_envs = venv.num_envs
        n_obs = venv.single_observation_space.shape[0]
        n_act = venv.single_action_space.shape[0]
        self.low, self.high = venv.single_action_space.low, venv.single_action_space.high
        g = math.sqrt(2.0)
        p: dict[str, torch.Tensor] = {}
        for net in ("policy_net", "value_net"):
            for i, (a, b) in enumerate(((n_obs, HIDDEN), (HIDDEN, HIDDEN))):
                p[f"mlp_extractor.{net}.{2 * i}.weight"], p[f"mlp_extractor.{net}.{2 * i}.bias"] = _linear(a, b, g)
        p["action_net.weight"], p["action_net.bias"] = _linear(HIDDEN, n_act, 0.01)
        p["value_net.weight"], p["value_net.bias"] = _linear(HIDDEN, 1, 1.0)
        with torch.no_grad():
            p["action_net.weight"].zero_()  # the untrained policy's mean: a zero residual
        p["log_std"] = torch.full((n_act,), float(hp.get("log_std_init", 0.0)), requires_grad=True)
        self.params = p
        self.optimizer = torch.optim.Adam(list(p.values()), lr=float(hp["learning_rate"]), eps=1e-5, fused=True)
        self.obs_rms, self.ret_rms = RunningMeanStd(shape=(n_obs,)), RunningMeanStd(shape=())
        self.returns = np.zeros(self.n_envs)
        self.clip_obs, self.clip_reward = float(hp.get("clip_obs", 10.0)), float(hp.get("clip_reward", 10.0))
        self.num_timesteps = 0
        raw, _ = venv.reset(seed=seed)
        self.obs_rms.update(raw)
        self.obs = self._normalize(raw)
        self.update_seconds = 0.0

    # -- normalisation (VecNormalize's arithmetic) -------------------------------------------------------------
    def _normalize(self, raw: np.ndarray) -> np.ndarray:
        rms = self.obs_rms
        return np.clip((raw - rms.mean) / np.sqrt(rms.var + 1e-8), -self.clip_obs, self.clip_obs).astype(np.float32)

    def _reward(self, reward: np.ndarray, done: np.ndarray) -> np.ndarray:
        self.returns = self.returns * float(self.hp["gamma"]) + reward
        self.ret_rms.update(self.returns)
        out = np.clip(reward / np.sqrt(self.ret_rms.var + 1e-8), -self.clip_reward, self.clip_reward)
        self.returns[done] = 0.0
        return out.astype(np.float32)

    # -- networks ----------------------------------------------------------------------------------------------
    def actor(self, x: torch.Tensor) -> torch.Tensor:
        """The action mean (the deterministic residual) of normalised observations ``x``."""
        p = self.params
        h = tanh(torch.addmm(p["mlp_extractor.policy_net.0.bias"], x, p["mlp_extractor.policy_net.0.weight"].t()))
        h = tanh(torch.addmm(p["mlp_extractor.policy_net.2.bias"], h, p["mlp_extractor.policy_net.2.weight"].t()))
        return torch.addmm(p["action_net.bias"], h, p["action_net.weight"].t())

    def critic(self, x: torch.Tensor) -> torch.Tensor:
        """The value of normalised observations ``x``."""
        p = self.params
        h = tanh(torch.addmm(p["mlp_extractor.value_net.0.bias"], x, p["mlp_extractor.value_net.0.weight"].t()))
        h = tanh(torch.addmm(p["mlp_extractor.value_net.2.bias"], h, p["mlp_extractor.value_net.2.weight"].t()))
        return torch.addmm(p["value_net.bias"], h, p["value_net.weight"].t()).squeeze(1)

    def actor_critic(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Action mean and value, the two first layers in one product of the concatenated weights."""
        p = self.params
        w = torch.cat([p["mlp_extractor.policy_net.0.weight"], p["mlp_extractor.value_net.0.weight"]])
        b = torch.cat([p["mlp_extractor.policy_net.0.bias"], p["mlp_extractor.value_net.0.bias"]])
        h = tanh(torch.addmm(b, x, w.t()))
        ha = tanh(torch.addmm(p["mlp_extractor.policy_net.2.bias"], h[:, :HIDDEN],
                              p["mlp_extractor.policy_net.2.weight"].t()))
        hc = tanh(torch.addmm(p["mlp_extractor.value_net.2.bias"], h[:, HIDDEN:],
                              p["mlp_extractor.value_net.2.weight"].t()))
        mean = torch.addmm(p["action_net.bias"], ha, p["action_net.weight"].t())
        return mean, torch.addmm(p["value_net.bias"], hc, p["value_net.weight"].t()).squeeze(1)

    def log_prob(self, mean: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Diagonal Gaussian log-density of ``actions`` summed over the action's entries."""
        log_std = self.params["log_std"]
        z = (actions - mean) * torch.exp(-log_std)
        return -0.5 * (z * z).sum(1) - log_std.sum() - 0.5 * math.log(2 * math.pi) * mean.shape[1]

    # -- rollout -----------------------------------------------------------------------------------------------
    def collect(self, noise: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """One rollout of ``n_steps`` vector steps: observations, actions, log-probs, advantages, returns.

        ``noise``: the standard normal draws of the actions, ``(n_steps, n_envs, n_act)`` (default: drawn).
        """
        n_steps, n, gamma = int(self.hp["n_steps"]), self.n_envs, float(self.hp["gamma"])
        n_obs, n_act = self.obs.shape[1], self.low.shape[0]
        obs = np.empty((n_steps, n, n_obs), np.float32)
        means = torch.empty(n_steps, n, n_act)
        actions = torch.empty(n_steps, n, n_act)
        rewards = np.empty((n_steps, n), np.float32)
        dones = np.empty((n_steps, n), bool)
        boot_at, boot_obs = [], []
        with torch.no_grad():
            std = torch.exp(self.params["log_std"])
            noise = torch.randn(n_steps, n, n_act) if noise is None else noise
            for t in range(n_steps):
                obs[t] = self.obs
                means[t] = self.actor(torch.from_numpy(self.obs))
                torch.add(means[t], noise[t] * std, out=actions[t])
                raw, reward, terminated, truncated, info = self.venv.step(
                    np.clip(actions[t].numpy(), self.low, self.high))
                done = terminated | truncated
                self.obs_rms.update(raw)
                self.obs = self._normalize(raw)
                rewards[t] = self._reward(reward, done)
                dones[t] = done
                ends = np.flatnonzero(truncated & ~terminated)
                if ends.size:  # bootstrapped below from V(final observation), normalised with today's statistics
                    boot_at.append((t, ends))
                    boot_obs.append(self._normalize(np.stack(info["final_obs"][ends]).astype(np.float32)))
            flat = torch.from_numpy(obs.reshape(-1, n_obs))
            values = self.critic(flat).view(n_steps, n).numpy()
            last_values = self.critic(torch.from_numpy(self.obs)).numpy()
            if boot_at:
                v_end = self.critic(torch.from_numpy(np.concatenate(boot_obs))).numpy()
                k = 0
                for t, ends in boot_at:
                    rewards[t, ends] += gamma * v_end[k:k + ends.size]
                    k += ends.size
            log_probs = self.log_prob(means.view(-1, n_act), actions.view(-1, n_act))
        lam = float(self.hp["gae_lambda"])
        advantages = np.empty_like(rewards)
        gae = np.zeros(n, np.float32)
        for t in reversed(range(n_steps)):
            next_values = last_values if t == n_steps - 1 else values[t + 1]
            keep = 1.0 - dones[t]
            delta = rewards[t] + gamma * next_values * keep - values[t]
            gae = delta + gamma * lam * keep * gae
            advantages[t] = gae
        self.num_timesteps += n_steps * n
        adv = torch.from_numpy(advantages.reshape(-1))
        return {"obs": flat, "actions": actions.view(-1, n_act), "log_probs": log_probs, "advantages": adv,
                "returns": adv + torch.from_numpy(values.reshape(-1)), "dones": torch.from_numpy(dones.reshape(-1))}

    # -- update ------------------------------------------------------------------------------------------------
    def loss(self, obs: torch.Tensor, actions: torch.Tensor, old_log_probs: torch.Tensor, advantages: torch.Tensor,
             returns: torch.Tensor) -> torch.Tensor:
        """sb3's PPO loss of one minibatch (autograd): clipped surrogate plus ``vf_coef`` times the value MSE."""
        clip, vf_coef = float(self.hp["clip_range"]), float(self.hp.get("vf_coef", 0.5))
        mean, values = self.actor_critic(obs)
        adv = advantages
        if adv.numel() > 1:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        ratio = torch.exp(self.log_prob(mean, actions) - old_log_probs)
        policy_loss = -torch.min(adv * ratio, adv * torch.clamp(ratio, 1 - clip, 1 + clip)).mean()
        return policy_loss + vf_coef * torch.nn.functional.mse_loss(returns, values)

    @torch.no_grad()
    def gradients(self, obs: torch.Tensor, actions: torch.Tensor, old_log_probs: torch.Tensor,
                  advantages: torch.Tensor, returns: torch.Tensor, chunk: int = 1000) -> None:
        """Set every parameter's ``.grad`` to the gradient of :meth:`loss`, by a hand-written backward pass.

        The same products as autograd's, without its graph, the zero-filled gradients of the split first
        layer, and most temporaries. The advantages are normalised over the whole minibatch; forward and
        backward then run on ``chunk`` rows at a time (activations that stay in cache), their gradients summed.
        """
        n = obs.shape[0]
        adv = advantages
        if n > 1:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        total: dict[str, torch.Tensor] = {}
        for s in range(0, n, chunk):
            part = self._chunk_gradients(obs[s:s + chunk], actions[s:s + chunk], old_log_probs[s:s + chunk],
                                         adv[s:s + chunk], returns[s:s + chunk], n)
            for name, g in part.items():
                if name in total:
                    total[name].add_(g)
                else:
                    total[name] = g
        for name, value in self.params.items():
            value.grad = total[name]

    def _chunk_gradients(self, obs: torch.Tensor, actions: torch.Tensor, old_log_probs: torch.Tensor,
                         adv: torch.Tensor, returns: torch.Tensor, n: int) -> dict[str, torch.Tensor]:
        """The loss gradient's share of these rows (normalised advantages ``adv``; ``n`` rows in the minibatch)."""
        p = self.params
        clip, vf_coef = float(self.hp["clip_range"]), float(self.hp.get("vf_coef", 0.5))
        w1 = torch.cat([p["mlp_extractor.policy_net.0.weight"], p["mlp_extractor.value_net.0.weight"]])
        b1 = torch.cat([p["mlp_extractor.policy_net.0.bias"], p["mlp_extractor.value_net.0.bias"]])
        h1 = torch.addmm(b1, obs, w1.t())
        np.tanh(h1.numpy(), out=h1.numpy())
        h1a, h1c = h1[:, :HIDDEN], h1[:, HIDDEN:]
        ha = torch.addmm(p["mlp_extractor.policy_net.2.bias"], h1a, p["mlp_extractor.policy_net.2.weight"].t())
        hc = torch.addmm(p["mlp_extractor.value_net.2.bias"], h1c, p["mlp_extractor.value_net.2.weight"].t())
        np.tanh(ha.numpy(), out=ha.numpy())
        np.tanh(hc.numpy(), out=hc.numpy())
        mean = torch.addmm(p["action_net.bias"], ha, p["action_net.weight"].t())
        values = torch.addmm(p["value_net.bias"], hc, p["value_net.weight"].t()).squeeze(1)
        # d loss / d log-prob: the clipped surrogate passes the gradient where min() takes the unclipped term
        log_std = p["log_std"]
        inv_std = torch.exp(-log_std)
        z = (actions - mean).mul_(inv_std)
        log_prob = (z * z).sum(1).mul_(-0.5) - log_std.sum() - 0.5 * math.log(2 * math.pi) * mean.shape[1]
        ratio = torch.exp(log_prob - old_log_probs)
        clipped = adv * torch.clamp(ratio, 1 - clip, 1 + clip)
        unclipped = adv * ratio
        inside = (ratio >= 1 - clip) & (ratio <= 1 + clip)
        coef = torch.where(inside | (unclipped < clipped), unclipped, 0.0).mul_(-1.0 / n)  # d loss / d log_prob
        g_log_std = (coef[:, None] * (z * z - 1.0)).sum(0)
        g_mean = z.mul_(inv_std).mul_(coef[:, None])
        g_values = (values - returns).mul_(2.0 * vf_coef / n)
        grads = {"log_std": g_log_std, "action_net.weight": g_mean.t() @ ha, "action_net.bias": g_mean.sum(0),
                 "value_net.weight": (g_values[None, :] @ hc), "value_net.bias": g_values.sum(0, keepdim=True)}
        g_ha = (g_mean @ p["action_net.weight"]).mul_(1.0 - ha * ha)
        g_hc = torch.outer(g_values, p["value_net.weight"][0]).mul_(1.0 - hc * hc)
        for net, g_h, h_in in (("policy_net", g_ha, h1a), ("value_net", g_hc, h1c)):
            w2 = p[f"mlp_extractor.{net}.2.weight"]
            grads[f"mlp_extractor.{net}.2.weight"] = g_h.t() @ h_in
            grads[f"mlp_extractor.{net}.2.bias"] = g_h.sum(0)
            g_in = (g_h @ w2).mul_(1.0 - h_in * h_in)
            grads[f"mlp_extractor.{net}.0.weight"] = g_in.t() @ obs
            grads[f"mlp_extractor.{net}.0.bias"] = g_in.sum(0)
        return grads

    def update(self, batch: dict[str, torch.Tensor], autograd: bool = False) -> None:
        """``n_epochs`` passes over the rollout in random minibatches of ``batch_size`` (sb3's ``train``).

        ``autograd``: gradients from :meth:`loss` by autograd instead of :meth:`gradients`.
        """
        size, bs = batch["obs"].shape[0], int(self.hp["batch_size"])
        params = list(self.params.values())
        keys = ("obs", "actions", "log_probs", "advantages", "returns")
        for _ in range(int(self.hp["n_epochs"])):
            order = torch.randperm(size)
            shuffled = [batch[k].index_select(0, order) for k in keys]
            for start in range(0, size, bs):
                minibatch = [v[start:start + bs] for v in shuffled]
                if autograd:
                    self.optimizer.zero_grad()
                    self.loss(*minibatch).backward()
                else:
                    self.gradients(*minibatch)
                torch.nn.utils.clip_grad_norm_(params, float(self.hp["max_grad_norm"]))
                self.optimizer.step()

    def learn(self, total_timesteps: int) -> LeanPPO:
        """Collect and update until ``total_timesteps`` more env steps are done (whole rollouts)."""
        end = self.num_timesteps + total_timesteps
        while self.num_timesteps < end:
            batch = self.collect()
            t0 = time.perf_counter()
            self.update(batch)
            self.update_seconds += time.perf_counter() - t0
        return self

    def save(self, directory: str | Path, config: Any, seed: int, command: str) -> Path:
        """Write ``policy.pth`` (sb3 ``MlpPolicy`` tensor names), ``normalization.npz`` and ``metadata.json``."""
        import ddhls_gym
        from ddhls_gym.agents.model_files import METADATA_FORMAT, write_model_directory
        from ddhls_gym.agents.policy import observation_names_of

        rms = self.obs_rms
        norm = {"mean": rms.mean, "var": rms.var, "count": np.float64(rms.count), "clip_obs": np.float64(self.clip_obs),
                "epsilon": np.float64(1e-8), "norm_obs": np.bool_(True)}
        meta = {"format": METADATA_FORMAT, "name": f"{config.group}_seed{seed}", "env_id": config.env_id,
                "env_version": config.env_id.rsplit("-", 1)[-1],
                "observation_names": observation_names_of(config.env_kwargs),
                "action_dim": int(self.low.shape[0]), "algo": "ppo", "seed": seed, "timesteps": self.num_timesteps,
                "n_envs": self.n_envs, "vec_env": "gymnasium vector env (SAME_STEP)", "env_kwargs": config.env_kwargs,
                "config": config.to_mapping(), "command": command, "trainer": "experiments/lean_ppo.py",
                "versions": {"ddhls_gym": ddhls_gym.__version__, "torch": torch.__version__}}
        write_model_directory(Path(directory), {k: v.detach() for k, v in self.params.items()}, norm, meta)
        return Path(directory)


# -- measurements ------------------------------------------------------------------------------------------------
def _config() -> Any:
    from ddhls_gym.agents.config import config_from_mapping

    return config_from_mapping(SETTINGS, "experiments/lean_ppo.py SETTINGS")


def lean_hyperparams(config: Any) -> dict[str, Any]:
    """The config's PPO hyperparameters with its ``log_std_init`` and observation clip."""
    return {**config.hyperparams, "log_std_init": config.policy_kwargs.get("log_std_init", 0.0),
            "clip_obs": config.normalize.get("clip_obs", 10.0)}


def make_lean(n_envs: int | None = None, seed: int = 0) -> LeanPPO:
    """A :class:`LeanPPO` of the shipped config on ``n_envs`` (default: the config's) batched envs."""
    from ddhls_gym.agents.vec_env import make_vector_env

    config = _config()
    venv = make_vector_env(ENV_ID, n_envs or config.n_envs, config.env_kwargs_resolved())
    return LeanPPO(venv, lean_hyperparams(config), seed)


def flops_per_sample(n_obs: int, n_act: int, hidden: int = HIDDEN) -> dict[str, int]:
    """Matrix-product FLOPs (2 per multiply-add) per sample of one update epoch and of one policy forward.

    Forward: actor ``n_obs → h → h → n_act``, critic ``n_obs → h → h → 1``. Backward: the weight gradient
    of every layer (as many FLOPs as its forward) and the input gradient of all but the first layers.
    """
    actor = [(n_obs, hidden), (hidden, hidden), (hidden, n_act)]
    critic = [(n_obs, hidden), (hidden, hidden), (hidden, 1)]
    fwd = sum(2 * a * b for a, b in actor + critic)
    back = fwd + sum(2 * a * b for a, b in actor[1:] + critic[1:])
    return {"forward": fwd, "backward": back, "epoch": fwd + back, "actor_forward": sum(2 * a * b for a, b in actor)}


def counted_flops(ppo: LeanPPO, batch: dict[str, torch.Tensor], size: int) -> float:
    """FLOPs per sample of one minibatch forward+backward as torch's ``FlopCounterMode`` counts them."""
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    idx = torch.arange(size)
    with counter:
        mean, values = ppo.actor_critic(batch["obs"][idx])
        loss = -(ppo.log_prob(mean, batch["actions"][idx]).mean()) + (values * values).mean()
        loss.backward()
    ppo.optimizer.zero_grad()
    return counter.get_total_flops() / size


def _sb3(seed: int = 0) -> tuple[Any, Any, int]:
    """sb3's PPO of :data:`SETTINGS` as ``ddhls-gym train`` builds it, after a warm-up rollout and update."""
    from stable_baselines3.common.vec_env import VecNormalize

    from ddhls_gym.agents.algorithms import build_model
    from ddhls_gym.agents.vec_env import make_batched_vec_env

    config = _config()
    venv = make_batched_vec_env(ENV_ID, config.n_envs, seed=seed, env_kwargs=config.env_kwargs_resolved())
    venv = VecNormalize(venv, gamma=float(config.hyperparams["gamma"]), **config.normalize)
    model = build_model(config, venv, seed)
    rollout = config.n_envs * int(config.hyperparams["n_steps"])
    model.learn(rollout)
    update = [0.0]
    inner = model.train

    def timed_train() -> None:
        t0 = time.perf_counter()
        inner()
        update[0] += time.perf_counter() - t0

    model.train = timed_train
    model.update_seconds = update
    return model, venv, rollout


def speed(rounds: int, steps: int) -> None:
    """(a) sb3 PPO and the lean PPO alternating: env-steps/s and the median paired ratio."""
    model, venv, rollout = _sb3()
    lean = make_lean()
    lean.learn(rollout)  # warm-up, as sb3's
    steps = max(rollout, steps // rollout * rollout)
    ratios = []
    for r in range(rounds):
        before, t0 = model.update_seconds[0], time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        elapsed = time.perf_counter() - t0
        sb3_rate, share = steps / elapsed, (model.update_seconds[0] - before) / elapsed
        before, t0 = lean.update_seconds, time.perf_counter()
        lean.learn(steps)
        elapsed = time.perf_counter() - t0
        lean_rate, lean_share = steps / elapsed, (lean.update_seconds - before) / elapsed
        ratios.append(lean_rate / sb3_rate)
        print(f"round {r}: sb3 {sb3_rate:8.0f} steps/s (update {share:4.0%})   lean {lean_rate:8.0f} steps/s "
              f"(update {lean_share:4.0%})   lean/sb3 {ratios[-1]:.2f}", flush=True)
    print(f"median paired ratio lean/sb3 over {rounds} rounds of {steps} steps: {np.median(ratios):.2f}")
    venv.close()
    lean.venv.close()


def _timed(f: Any) -> float:
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def update_gemms(bs: int, n_obs: int, n_act: int) -> Any:
    """A function doing the matrix products of one minibatch's forward and backward (random data), nothing else."""
    h2 = 2 * HIDDEN
    x, w1, b1 = torch.randn(bs, n_obs), torch.randn(h2, n_obs), torch.randn(h2)
    h1, h, g = torch.randn(bs, h2), torch.randn(bs, HIDDEN), torch.randn(bs, HIDDEN)
    w2, w3, wv = torch.randn(HIDDEN, HIDDEN), torch.randn(n_act, HIDDEN), torch.randn(1, HIDDEN)
    g3, gv = torch.randn(bs, n_act), torch.randn(bs)

    def run() -> None:
        torch.addmm(b1, x, w1.t())
        for half in (h1[:, :HIDDEN], h1[:, HIDDEN:]):
            torch.mm(half, w2.t())
            g.t() @ half
            g @ w2
            g.t() @ x
        h @ w3.t(), h @ wv.t(), g3.t() @ h, gv[None, :] @ h, g3 @ w3, torch.outer(gv, wv[0])

    return run


def update_alone(rounds: int) -> None:
    """(b) The update on one rollout: lean, sb3 and the bare matrix products alternating; FLOPs and GFLOP/s."""
    model, venv, rollout = _sb3()
    inner_train = model.train
    lean = make_lean()
    batch = lean.collect()
    n_obs, n_act = batch["obs"].shape[1], batch["actions"].shape[1]
    f = flops_per_sample(n_obs, n_act)
    bs = int(lean.hp["batch_size"])
    print(f"FLOPs per sample: forward {f['forward']}, backward {f['backward']}, epoch {f['epoch']} (counted by "
          f"torch FlopCounterMode: {counted_flops(lean, batch, bs):.0f}); actor forward {f['actor_forward']}")
    epochs = int(lean.hp["n_epochs"]) * rollout
    gemms = update_gemms(bs, n_obs, n_act)
    a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
    times: dict[str, list[float]] = {"lean": [], "sb3": [], "matrix products only": [], "sgemm 1024^3": []}
    for _ in range(rounds):
        times["lean"].append(_timed(lambda: lean.update(batch)))
        times["sb3"].append(_timed(inner_train))
        times["matrix products only"].append(_timed(lambda: [gemms() for _ in range(epochs // bs)]))
        times["sgemm 1024^3"].append(_timed(lambda: a @ b))
    for name, ts in times.items():
        if name == "sgemm 1024^3":
            print(f"reference sgemm 1024^3 on one thread: {2 * 1024**3 / np.median(ts) / 1e9:5.1f} GFLOP/s "
                  f"(best {2 * 1024**3 / min(ts) / 1e9:5.1f})")
            continue
        rate = epochs / np.median(ts)
        print(f"update alone, {name:20s}: {np.median(ts) * 1e3:6.1f} ms per rollout of {rollout} x "
              f"{epochs // rollout} epochs, {rate:7.0f} samples/s per epoch, {rate * f['epoch'] / 1e9:5.1f} GFLOP/s "
              f"(best {epochs / min(ts):7.0f} samples/s, {epochs / min(ts) * f['epoch'] / 1e9:5.1f} GFLOP/s)")
    ratio = np.array(times["sb3"]) / np.array(times["lean"])
    share = np.array(times["matrix products only"]) / np.array(times["lean"])
    print(f"median paired ratios: sb3/lean update time {np.median(ratio):.2f}; "
          f"products-only/lean {np.median(share):.2f}")
    venv.close()
    lean.venv.close()


def collection_alone(rounds: int, n_steps: int = 1000) -> None:
    """(b) µs per vector step of the lean collection against the env step alone on zero actions, alternating.

    The collection: env step, normalisation and actor forward per step, the critic and GAE once per rollout;
    ``n_steps`` covers whole episodes (their resets included).
    """
    for n in (64, 256):
        lean = make_lean(n)
        zeros = np.zeros((n, lean.low.shape[0]), np.float32)
        rollouts = max(1, n_steps // int(lean.hp["n_steps"]))
        lean.collect()
        coll, env = [], []
        for _ in range(rounds):
            coll.append(_timed(lambda ppo=lean, k=rollouts: [ppo.collect() for _ in range(k)]) / n_steps)
            env.append(_timed(lambda ppo=lean, a=zeros: [ppo.venv.step(a) for _ in range(n_steps)]) / n_steps)
        c, e = np.median(coll), np.median(env)
        print(f"collection {n:3d} envs: {c * 1e6:6.0f} us per vector step ({n / c:7.0f} env-steps/s); env step alone "
              f"{e * 1e6:6.0f} us ({n / e:7.0f} env-steps/s); env share of collection (median paired) "
              f"{np.median(np.array(env) / np.array(coll)):.2f}")
        lean.venv.close()


def train(out: Path, seeds: list[int], timesteps: int) -> None:
    """(c) Train the lean PPO for ``timesteps`` per seed; write ``out/seed<k>``."""
    config = _config()
    for seed in seeds:
        t0 = time.perf_counter()
        lean = make_lean(seed=seed)
        lean.learn(timesteps)
        elapsed = time.perf_counter() - t0
        command = shlex.join([sys.executable, *sys.argv])
        path = lean.save(out / f"seed{seed}", config, seed, command)
        print(f"trained seed {seed}: {lean.num_timesteps} steps in {elapsed:.1f} s "
              f"({lean.num_timesteps / elapsed:.0f} steps/s) -> {path}")
        lean.venv.close()


def main(argv: list[str] | None = None) -> None:
    """Run the measurements of the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=96000, help="env steps per timed learn (whole rollouts)")
    parser.add_argument("--parts", default="speed,update,collect", help="comma-separated: speed,update,collect,train")
    parser.add_argument("--out", type=Path, default=Path("/tmp/lean/runs"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--timesteps", type=int, default=400_000)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    parts = args.parts.split(",")
    if "speed" in parts:
        speed(args.rounds, args.steps)
    if "update" in parts:
        update_alone(max(args.rounds, 15))
    if "collect" in parts:
        collection_alone(args.rounds)
    if "train" in parts:
        train(args.out, args.seeds, args.timesteps)


if __name__ == "__main__":
    main()
