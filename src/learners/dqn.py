"""DQN on the joint action (the thesis's single-agent baseline, §7.1.6) with double-Q and running
reward and return standardisation, both by a scale only.

One agent sees the global state s and picks u among all n_actions ** n_agents joint actions.
On a mini-batch of random transitions (s, u, r, terminated, s', G), G the discounted return from
(s, u) to the end of its training episode (stored with the transition when the episode ended):

    r̃  = r / σ_r                                        (standardise_rewards)
    u* = argmax_u' Q(s', u'; φ)                           (double_q; else argmax of the target net)
    y  = r̃ + γ (1 − terminated) σ_G · Q(s', u*; φ_targ)  (a time-limit cut still bootstraps)
    ỹ  = y / σ_G                                          (standardise_returns)
    L(φ) = mean (Q(s, u; φ) − ỹ)²

σ_r is the running std of the rewards and σ_G a running scale of the return in units of r̃, so
the network learns Q / σ_G and σ_G · Q(s', ·; φ_targ) turns the target network's output back
into return units before the bootstrap. ``return_scale_from`` picks σ_G's statistic:

- ``episodes``: σ_G = sqrt(E[G²]) / σ_r, the root mean square of the sampled transitions'
  returns-to-go. It is computed from rewards alone, so nothing the network outputs feeds into it.
- ``targets``: σ_G = sqrt(E[y²]), of the bootstrapped targets (EPyMARL's statistic, there with a
  mean shift). y holds σ_G · Q(s', u*), so σ_G feeds on itself: once γ Q(s', u*; φ_targ) at the
  max over the joint actions has a root mean square above 1 (the max overestimates), the
  targets' RMS exceeds σ_G, σ_G rises and the next targets with it. At 10 pistons with the
  thesis's settings it went 1.2 -> 1.1e3 in 6.5k updates and to inf at update 7.7k (seed 1).

Neither subtracts a mean: dividing every reward by one σ_r > 0 scales every return alike, and so
does dividing every Q value by one σ_G > 0, so argmax_u Q(s, u) and the optimal policy stay the
same. Subtracting the mean reward would add −μ_r per step, which with a per-step time penalty
moves long and short episodes' returns apart and can flip the greedy choice (tests/test_dqn.py
shows one such case). EPyMARL's return standardisation also shifts by μ_G; a shift of every Q
value alike keeps the argmax, but it is left out here too.

``standardisation: thesis`` (``thesis_targets``) computes the targets as the thesis's code did,
mean shifts included, for reproducing its DQN runs; it can change the optimal policy. It also
changes the discount: the network regresses on ỹ = (y − μ_G)/σ_G while the bootstrap reads its
output as if it were in y's units, q' = (Q(s', u*; φ_targ) − μ_G)/σ_G, so

    ỹ = const + r̃ / σ_G + (γ / σ_G²) · Q(s', u*; φ_targ),

a Bellman backup with discount γ / σ_G². With σ_G ≈ 1.3–1.4 (10 pistons) that is ≈ 0.54 instead
of 0.99: a short-horizon, strongly contracting backup. ``scale`` keeps γ, and with γ = 0.99 and
the max over 1,024 or 32,768 joint actions its Q values diverge on Pistonball (docs/results.md
§6); the thesis's runs are reproduced with ``thesis``.
"""
from __future__ import annotations

import copy
from typing import Any, Mapping

import torch

from ..components.transition_buffer import TransitionBatch
from ..controllers.dqn import check_joint_fits
from ..envs.base import EnvInfo
from ..envs.single_agent_view import joint_size
from ..registry import envs, learners
from ..utils.running_stats import RunningMeanStd
from .discrete_base import DiscreteLearner
from .targets import TargetUpdater, adam, grad_step, td_target


def _inner_env_info(cfg: Mapping[str, Any]) -> EnvInfo | None:
    """The wrapped env's EnvInfo (agents and per-agent actions), or None if it cannot be built
    (the config check reports that on its own, right after)."""
    try:
        env = envs.get(cfg["env"]).from_args(dict(cfg.get("env_args") or {}))
    except Exception:  # noqa: BLE001 - reported by validate's own env check
        return None
    try:
        return env.get_env_info()
    finally:
        env.close()


def q_at(agent: Any, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """Q(x, u) for one joint action per row: the agent's ``q_of`` where it has one (reading only
    those actions' output weights), else its full output gathered."""
    if hasattr(agent, "q_of"):
        return agent.q_of(x, actions)
    return agent(x).gather(-1, actions.unsqueeze(-1)).squeeze(-1)


def _fits(n_joint: int, input_dim: int, cfg: Mapping[str, Any]) -> bool:
    try:
        check_joint_fits(n_joint, input_dim, cfg)
    except ValueError:
        return False
    return True


@learners.register("dqn")
class DQNLearner(DiscreteLearner):
    # contracts.Learner: one agent acting for all (single_agent_view), Q over the joint action
    buffer, controller_output, single_agent = "transition_discrete", "joint_q", True
    # key_readers: the config keys it reads
    reads_keys = frozenset({"double_q", "standardise_rewards", "standardise_returns", "standardisation",
        "return_scale_from"})
    transferable: dict[str, str] = {}  # one joint-action network, sized by the agent count: nothing transfers

    @classmethod
    def check_config(cls, cfg: Mapping[str, Any]) -> None:
        """DQN needs the single-agent view, and its joint-action network must fit in memory."""
        if not cfg.get("single_agent_view"):
            raise ValueError("single_agent_view: DQN acts on the joint action and needs single_agent_view: True")
        info = _inner_env_info(cfg)
        if info is not None and info.discrete:
            n, N = info.n_actions, info.n_agents
            try:
                check_joint_fits(joint_size(n, N), info.state_shape, cfg,
                                 what=f"{N} agents with {n} actions each make {n}^{N} = ")
            except ValueError as e:
                fits = next((k for k in range(N - 1, 0, -1) if _fits(joint_size(n, k), info.state_shape, cfg)), 0)
                raise ValueError(f"{e} (at most {fits} agents fit)") from None

    def __init__(self, mac: Any, info: EnvInfo, cfg: Any) -> None:
        if info.n_agents != 1:
            raise ValueError(f"single_agent_view: DQN needs one agent, the env has {info.n_agents} "
                             f"(set single_agent_view=True)")
        self.mac, self.cfg, self.gamma = mac, cfg, float(cfg.gamma)
        self.target_agent = copy.deepcopy(mac.agent)
        self.params = list(mac.agent.parameters())
        self.optimiser = adam(self.params, cfg.lr, cfg.optimizer_epsilon, fused=True)  # fused: 4× foreach on the 8.4M-float head
        self.update_targets = TargetUpdater(cfg.target_update_mode, cfg.target_update_interval, cfg.target_tau)
        self.reward_stats = RunningMeanStd() if cfg.standardise_rewards else None
        self.return_stats = RunningMeanStd() if cfg.standardise_returns else None
        self.n_updates = 0

    def return_scale(self) -> torch.Tensor:
        """σ_G, the scale of the return in units of r̃ (1 without standardise_returns): with
        ``return_scale_from: episodes`` sqrt(E[G²]) / σ_r, G the sampled returns-to-go; with
        ``targets`` sqrt(E[y²]) of the bootstrapped targets (see the module doc)."""
        if self.return_stats is None:
            return torch.ones((), device="cpu")
        if self.cfg.standardisation == "thesis":
            return self.return_stats.var.float().sqrt().clamp(min=1e-6)
        if self.cfg.return_scale_from == "targets":
            return self.return_stats.rms()
        sigma_r = self.reward_stats.var.float().sqrt().clamp(min=1e-6) if self.reward_stats is not None else 1.0
        return (self.return_stats.rms() / sigma_r).clamp(min=1e-6)

    def _observe_returns(self, batch: TransitionBatch) -> None:
        """Add the batch's known returns-to-go (raw rewards; NaN where a transition has none) to σ_G's statistic."""
        g = batch.return_to_go
        if g is None:
            raise ValueError("return_scale_from: episodes needs the transitions' returns-to-go "
                             "(the parallel runner stores them); the batch has none")
        self.return_stats.update(g[~torch.isnan(g)])

    def targets(self, batch: TransitionBatch) -> torch.Tensor:
        """ỹ for every transition of the batch (updates the running statistics)."""
        if self.cfg.standardisation == "thesis":
            return self.thesis_targets(batch)
        s_next, reward = batch.next_obs[:, 0], batch.reward
        if self.reward_stats is not None:
            self.reward_stats.update(reward)
            reward = self.reward_stats.standardise(reward)  # r̃ = r / σ_r (no shift)
        q_next_target = self.next_q(s_next)  # Q(s', u*; φ_targ): (B,)
        with torch.no_grad():
            # σ_G · Q(s', u*; φ_targ), with σ_G from before this batch: the network's units so far
            next_q = q_next_target * self.return_scale()
            y = td_target(reward, batch.terminated, next_q, self.gamma)  # r̃ + γ (1 − terminated) ...
            if self.return_stats is not None:
                if self.cfg.return_scale_from == "targets":
                    self.return_stats.update(y)
                else:
                    self._observe_returns(batch)
                y = y / self.return_scale()  # ỹ = y / σ_G (no shift)
        return y

    def next_q(self, s_next: torch.Tensor) -> torch.Tensor:
        """Q(s', u*; φ_targ), u* the online network's argmax (double_q) or the target's own max."""
        with torch.no_grad():
            if self.cfg.double_q:
                best = self.mac.agent(s_next).max(-1).indices  # u* = argmax_u' Q(s', u'; φ) (max: 2× argmax)
                return q_at(self.target_agent, s_next, best)
            return self.target_agent(s_next).max(-1).values

    def thesis_targets(self, batch: TransitionBatch) -> torch.Tensor:
        """``standardisation: thesis``, the thesis's code with its mean shifts:
        r̃ = (r − μ_r)/σ_r; y = r̃ + γ (1 − terminated) (Q(s', u*; φ_targ) − μ_G)/σ_G with (μ_G, σ_G)
        from before this batch; then (μ_G, σ_G) take in y and ỹ = (y − μ_G)/σ_G."""
        reward = batch.reward
        if self.reward_stats is not None:
            self.reward_stats.update(reward)
            reward = self.reward_stats.standardise(reward, shift=True)
        q_next = self.next_q(batch.next_obs[:, 0])
        if self.return_stats is not None:
            q_next = self.return_stats.standardise(q_next, shift=True)
        y = td_target(reward, batch.terminated, q_next, self.gamma)
        if self.return_stats is not None:
            self.return_stats.update(y)
            y = self.return_stats.standardise(y, shift=True)
        return y

    def train(self, batch: TransitionBatch, t_env: int) -> dict[str, float]:
        y = self.targets(batch)  # ỹ = (r̃ + γ (1 − terminated) σ_G Q(s', u*; φ_targ)) / σ_G
        q_taken = q_at(self.mac.agent, batch.obs[:, 0], batch.actions[:, 0])  # Q(s, u; φ)
        loss = (q_taken - y).pow(2).mean()  # L(φ) = mean (Q(s, u; φ) − ỹ)²
        grad_norm = grad_step(self.optimiser, self.params, loss, self.cfg.grad_norm_clip)
        self.n_updates += 1
        self.update_targets(self.n_updates, [(self.target_agent, self.mac.agent)])
        stats = {"loss": loss.item(), "grad_norm": grad_norm, "q_taken_mean": float(q_taken.detach().mean()),
                 "target_mean": float(y.mean())}
        if self.reward_stats is not None:
            stats["reward_std"] = float(self.reward_stats.var.sqrt())
        if self.return_stats is not None:
            stats["return_std"] = float(self.return_scale())
        return stats

    def checkpointed(self) -> dict[str, Any]:
        return {"mac": self.mac, "target_agent": self.target_agent, "optimiser": self.optimiser,
                "reward_stats": self.reward_stats, "return_stats": self.return_stats}
