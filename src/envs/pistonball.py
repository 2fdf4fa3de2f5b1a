"""Pistonball (PettingZoo butterfly.pistonball_v6) with the thesis's flag observations (SPEC §2.1).

Observations and state are built from the raw physics (``env.unwrapped`` ball and pistons),
never from rendered images. The raw AEC env is driven with one ``step`` per piston per cycle,
exactly as PettingZoo's parallel wrapper does, so its dynamics and returns are unchanged.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ..registry import envs
from .base import EnvInfo, MultiAgentEnv, generator_state, set_generator_state
from .headless import pygame_frame

OBS_FLAGS = 4  # over me, over left neighbour, over right neighbour, ball bottom above my reference height
# flag 4's reference height: the piston body's position, 5 px below its top (the thesis's
# wrapper), or the piston's top edge
FLAG4_REFERENCES = ("body", "top")


def ball_over_pistons(ball_x: float, radius: float, piston_left: np.ndarray, piston_width: float) -> np.ndarray:
    """Flag per piston: some part of the ball lies inside the piston's horizontal span."""
    return (ball_x - radius < piston_left + piston_width) & (ball_x + radius > piston_left)


def flag_observations(over: np.ndarray, ball_bottom_y: float, piston_top_y: np.ndarray) -> np.ndarray:
    """(n, 4) flags from the per-piston 'ball over' flags; flag 4: the ball's bottom is higher
    than ``piston_top_y`` (each piston's reference height); pymunk y grows downward."""
    n = over.shape[0]
    left = np.zeros(n, dtype=bool)
    left[1:] = over[:-1]  # the left-most piston has a wall on its left
    right = np.zeros(n, dtype=bool)
    right[:-1] = over[1:]
    visible = over | left | right
    above = ball_bottom_y < piston_top_y  # smaller y = higher on screen
    return np.stack([over, left, right, visible & above], axis=1).astype(np.float32)


@envs.register("pistonball")
class PistonballEnv(MultiAgentEnv):
    """Pistonball with global reward, flag observations and 2/3 discrete or continuous actions."""

    action_types = ("discrete", "continuous")

    @classmethod
    def action_type_for(cls, env_args: Mapping[str, Any]) -> str:
        return "continuous" if env_args.get("continuous", False) else "discrete"

    def __init__(self, n_pistons: int = 15, time_penalty: float = -0.25, continuous: bool = False,
                 n_actions: int = 2, max_cycles: int = 125, random_drop: bool = True,
                 random_rotate: bool = True, ball_mass: float = 0.75, ball_friction: float = 0.3,
                 ball_elasticity: float = 1.5, time_penalty_on_end: bool = False,
                 flag4_reference: str = "body") -> None:
        from pettingzoo.butterfly.pistonball import pistonball

        if flag4_reference not in FLAG4_REFERENCES:
            raise ValueError(f"env_args.flag4_reference: must be one of {', '.join(FLAG4_REFERENCES)}, "
                             f"got {flag4_reference!r}")
        if not continuous and n_actions not in (2, 3):
            raise ValueError(f"env_args.n_actions: must be 2 (down, up) or 3 (down, stay, up), got {n_actions}")
        self.continuous = bool(continuous)
        self.n_actions = 1 if continuous else int(n_actions)
        self._raw = pistonball.raw_env(
            n_pistons=n_pistons, time_penalty=time_penalty, continuous=continuous,
            random_drop=random_drop, random_rotate=random_rotate, ball_mass=ball_mass,
            ball_friction=ball_friction, ball_elasticity=ball_elasticity, max_cycles=max_cycles,
            render_mode=None)
        self.n_agents = int(n_pistons)
        self.max_cycles = int(max_cycles)
        # PettingZoo (and the thesis's copy of it) leaves the time penalty out of the step that
        # gets the ball to the wall; True adds it there too
        self.end_penalty = float(time_penalty) if time_penalty_on_end else 0.0
        self.flag4_reference = flag4_reference
        u = self._raw
        self._piston_left = u.wall_width + u.piston_width * np.arange(self.n_agents, dtype=np.float64)
        # discrete choice -> raw pistonball action (0 down, 1 stay, 2 up)
        self._raw_action = np.array([0, 2] if self.n_actions == 2 else [0, 1, 2])
        self._obs = np.zeros((self.n_agents, OBS_FLAGS), dtype=np.float32)
        self._state = np.zeros(self.n_agents, dtype=np.float32)

    def _observe(self) -> None:
        u = self._raw
        bx, by = u.ball.position
        over = ball_over_pistons(bx, u.ball_radius, self._piston_left, u.piston_width)
        body_y = np.fromiter((p.position[1] for p in u.pistonList), np.float64, self.n_agents)
        reference = body_y if self.flag4_reference == "body" else body_y - u.piston_radius  # top edge
        self._obs = flag_observations(over, by + u.ball_radius, reference)
        self._state = over.astype(np.float32)

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        self._raw.reset(seed=seed)
        self._observe()
        return self.get_obs(), self.get_state()

    def step(self, actions: Sequence | np.ndarray) -> tuple[float, bool, bool, dict]:
        u = self._raw
        acts = np.asarray(actions)
        if self.continuous:
            acts = np.clip(acts.reshape(self.n_agents, 1), -1.0, 1.0).astype(np.float32)
        else:
            acts = self._raw_action[acts.reshape(self.n_agents).astype(np.int64)]
        for a in acts:  # one AEC step per piston per cycle, as PettingZoo's parallel wrapper
            u.step(a)
        self._observe()
        terminated = bool(u.terminate)
        reward = float(u.rewards[u.agents[0]]) + (self.end_penalty if terminated else 0.0)
        truncated = bool(u.truncate) and not terminated
        return reward, terminated, truncated, {}

    def get_obs(self) -> np.ndarray:
        return self._obs.copy()

    def get_state(self) -> np.ndarray:
        return self._state.copy()

    def get_env_info(self) -> EnvInfo:
        # entities (thesis §7.1.5): each piston observes itself, one entity of its 4 flags; the
        # state has one entity per piston, its 'ball over me' flag (sizes independent of n_pistons)
        entities = {"obs_entity_dim": OBS_FLAGS, "state_entity_dim": 1}
        if self.continuous:
            return EnvInfo(self.n_agents, OBS_FLAGS, self.n_agents, self.max_cycles, "continuous", 1,
                           (-1.0,), (1.0,), **entities)
        return EnvInfo(self.n_agents, OBS_FLAGS, self.n_agents, self.max_cycles, "discrete", self.n_actions,
                       **entities)

    def render(self) -> np.ndarray:
        """The current state as pygame draws it, (560, 80 + 40 * n_pistons, 3) uint8. The raw env is
        built without a render mode, so training never draws; this switches it on for one frame."""
        u = self._raw
        u.render_mode = "rgb_array"
        try:
            return pygame_frame(u.render, "pistonball")
        finally:
            u.render_mode = None

    def rng_state(self) -> dict:
        return generator_state(self._raw.np_random)

    def set_rng_state(self, state: dict) -> None:
        set_generator_state(self._raw.np_random, state)

    def close(self) -> None:
        self._raw.close()
