"""``FormationEnv``: the formation-control task as a Gymnasium environment.

Each episode is one lockstep session on the server: ``reset`` creates it from a scenario (the
``paper`` preset by default) with the chosen followers' controller set to ``external``, and
``step`` sends their commands τ and returns the next control instant. The rest of the swarm,
the current, the actuator faults and the scenario's events run as in any session.

Observation: a ``(n_followers, 34)`` float64 array, one row per chosen follower in the order
of ``follower_ids``; the columns are named by :data:`FEATURES`:

====== ===================================================================== ==============
cols   what                                                                   frame
====== ===================================================================== ==============
0-5    formation error z₁ (paper eq. 15), m and rad                          earth (NED)
6-11   velocity error z₂ (eq. 16), m/s and rad/s                             earth
12-17  lower bound on z₁ (−c_l ρ)                                            earth
18-23  upper bound on z₁ (c_u ρ)                                             earth
24-26  attitude φ, θ, ψ, rad                                                 earth
27-32  body velocity ν: u, v, w (m/s), p, q, r (rad/s)                        body
33     1 while the follower is in formation and observed, else 0 (row zero)
====== ===================================================================== ==============

Every value is clipped to ±:data:`OBS_LIMIT` (far beyond anything the vehicles reach), so the
observation always lies in its space.

Action: a ``(n_followers, 6)`` array (or the same flattened) of body-frame commands, N and
N·m, within ±``tau_max``; values beyond are clipped. A follower out of formation is sent
nothing (its row is ignored).

Reward after each step, over the followers observed: ``−Σ‖z₁‖² − c·Σ‖τ/τ_max‖²`` with z₁ of
the new observation and τ the (clipped) command just sent; ``c`` is ``effort_weight``.

``terminated`` when an observed follower's z₁ leaves (lower, upper) on any channel, or the run
fails (numerical failure, or a reply later than ``timeout_ms`` under ``on_timeout="fail"``).
Over an acoustic channel (the scenario's ``comms``) ``info["message_age_s"]`` maps each
observed follower to the age of the parent message its reference comes from, s; the
observation array is the same on every channel.

``truncated`` when the scenario's end is reached (or the session was deleted); the observation
returned then is the last control instant's.
"""

from __future__ import annotations

import copy
from typing import Any, Mapping, Sequence

import gymnasium
import numpy as np
from gymnasium import spaces

from .client import Client
from .controller import Controller, End, Observation
from .errors import ApiError

#: Observation column names, in order.
FEATURES: tuple[str, ...] = (
    *(f"z1_{k}" for k in range(1, 7)), *(f"z2_{k}" for k in range(1, 7)),
    *(f"lower_{k}" for k in range(1, 7)), *(f"upper_{k}" for k in range(1, 7)),
    "phi", "theta", "psi", "u", "v", "w", "p", "q", "r", "active",
)
#: Bound of every continuous observation column.
OBS_LIMIT = 1.0e6
#: The environment's id in Gymnasium's registry.
ENV_ID = "auvswarm/Formation-v0"


class FormationEnv(gymnasium.Env):
    """Formation control of the chosen followers of a scenario, one control instant a step.

    Parameters: ``base_url``, ``token`` (or a ready ``client``) of the server; ``scenario``
    (a scenario document; default the ``preset`` fetched from the server, ``paper``);
    ``followers`` (ids to control; default every follower); ``duration_s`` (overrides the
    scenario's); ``effort_weight`` (c of the reward, default 0.01); ``period_samples``,
    ``timeout_ms`` and ``on_timeout`` of the external controller (defaults 1, 60000 and
    ``fail``, so a stalled policy ends its episode instead of silently holding its command);
    ``performance`` (the bound's parameters, default the paper's); ``frame_skip`` (control
    instants each action is held for, default 1).
    """

    metadata = {"render_modes": []}

    def __init__(self, base_url: str = "http://127.0.0.1:8080", token: str | None = None, *,
                 client: Client | None = None, scenario: Mapping[str, Any] | None = None,
                 preset: str = "paper", followers: Sequence[int] | None = None,
                 duration_s: float | None = None, effort_weight: float = 0.01,
                 period_samples: int = 1, timeout_ms: int = 60_000, on_timeout: str = "fail",
                 performance: Mapping[str, Any] | None = None, frame_skip: int = 1) -> None:
        super().__init__()
        self.client = client if client is not None else Client(base_url, token)
        self._owns_client = client is None
        base = copy.deepcopy(dict(scenario)) if scenario is not None else self.client.preset(preset)
        known = [int(f["id"]) for f in base["followers"]]
        self.follower_ids: list[int] = list(known if followers is None else followers)
        unknown = sorted(set(self.follower_ids) - set(known))
        if unknown or not self.follower_ids:
            raise ValueError(f"followers: {unknown or 'none'} not in the scenario's {known}")
        if duration_s is not None:
            base["duration_s"] = duration_s
        external: dict[str, Any] = {"kind": "external", "period_samples": period_samples,
                                    "timeout_ms": timeout_ms, "on_timeout": on_timeout}
        if performance is not None:
            external["performance"] = dict(performance)
        for f in base["followers"]:
            if int(f["id"]) in self.follower_ids:
                f["controller"] = dict(external)
        self.scenario: dict[str, Any] = base
        self.effort_weight = float(effort_weight)
        if frame_skip < 1:
            raise ValueError(f"frame_skip: must be at least 1 (got {frame_skip})")
        self.frame_skip = int(frame_skip)
        tau_max = np.array(base.get("tau_max", [300.0] * 6), dtype=np.float64)
        n = len(self.follower_ids)
        self.tau_max = np.tile(tau_max, (n, 1))
        self.action_space = spaces.Box(-self.tau_max, self.tau_max, dtype=np.float64)
        high = np.full((n, len(FEATURES)), OBS_LIMIT)
        high[:, -1] = 1.0
        low = -high
        low[:, -1] = 0.0
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        #: The current episode's session id and controller connection.
        self.session_id: str | None = None
        self.controller: Controller | None = None
        #: The server's compute time for the last step's samples, µs (kept out of ``info``,
        #: which must be the same for the same seed and actions).
        self.last_compute_us: float | None = None
        self._last_obs: np.ndarray | None = None
        self._last_info: dict[str, Any] = {}

    # --- episode ------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode: a new session with scenario seed ``seed`` (or one drawn from the
        environment's generator), connected in lockstep; returns the first control instant."""
        super().reset(seed=seed)
        self._end_episode()
        session_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63 - 1))
        session = self.client.create_session(scenario=self.scenario, seed=session_seed,
                                             mode="fast")
        self.session_id = session["id"]
        self.controller = self.client.controller(self.session_id)
        frame = self.controller.recv()
        if isinstance(frame, End):
            raise RuntimeError(f"the session ended before its first control instant: {frame}")
        obs, info = self._observe(frame)
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Sends τ for the observed followers and runs to the next control instant."""
        if self.controller is None or self._last_obs is None:
            raise RuntimeError("call reset() before step()")
        if self.controller.end is not None:
            raise RuntimeError("the episode is over: call reset()")
        tau = np.asarray(action, dtype=np.float64).reshape(self.tau_max.shape)
        if not np.all(np.isfinite(tau)):
            raise ValueError("action: every command must be finite")
        tau = np.clip(tau, -self.tau_max, self.tau_max)
        active = self._last_obs[:, -1] > 0.5
        commands = {fid: tau[i] for i, fid in enumerate(self.follower_ids) if active[i]}
        hold = self.frame_skip if self.frame_skip > 1 else None
        frame = self.controller.step(commands, steps=hold)
        if isinstance(frame, End):
            obs = self._last_obs.copy()
            info = copy.deepcopy(self._last_info)
            info.update(end_state=frame.state, end_reason=frame.reason)
            reward = self._reward(obs, tau, active)
            failed = frame.state == "failed"
            return obs, reward, failed, not failed, info
        obs, info = self._observe(frame)
        reward = self._reward(obs, tau, active)
        terminated = bool(info["violated"])
        return obs, reward, terminated, False, info

    def close(self) -> None:
        """Ends the episode's session (deleted on the server) and the client it made."""
        self._end_episode()
        if self._owns_client:
            self.client.close()
            self._owns_client = False

    # --- helpers ------------------------------------------------------------------------

    def _end_episode(self) -> None:
        if self.controller is not None:
            self.controller.close()
            self.controller = None
        if self.session_id is not None:
            try:
                self.client.delete_session(self.session_id)
            except ApiError as exc:
                if exc.status != 404:
                    raise
            self.session_id = None
        self._last_obs = None

    def _observe(self, frame: Observation) -> tuple[np.ndarray, dict[str, Any]]:
        obs = np.zeros(self.observation_space.shape, dtype=np.float64)
        violated: list[int] = []
        for i, fid in enumerate(self.follower_ids):
            f = frame.followers.get(fid)
            if f is None:
                continue
            obs[i, :-1] = np.concatenate((f.z1, f.z2, f.lower, f.upper, f.eta[3:], f.nu))
            obs[i, -1] = 1.0
            flagged = frame.raw["followers"][str(fid)].get("bound_violation", False)
            if f.bound_violated or flagged:
                violated.append(fid)
        np.clip(obs, self.observation_space.low, self.observation_space.high, out=obs)
        self.last_compute_us = frame.compute_us
        info = {"t": frame.t, "step": frame.step,
                "active": [fid for fid in self.follower_ids if fid in frame.followers],
                "violated": violated}
        ages = {fid: f.parent_message_age_s for fid, f in frame.followers.items()
                if fid in self.follower_ids and f.parent_message_age_s is not None}
        if ages:
            info["message_age_s"] = ages
        self._last_obs, self._last_info = obs, info
        return obs.copy(), copy.deepcopy(info)

    def _reward(self, obs: np.ndarray, tau: np.ndarray, sent: np.ndarray) -> float:
        observed = obs[:, -1] > 0.5
        error = float(np.sum(obs[observed, 0:6] ** 2))
        effort = float(np.sum((tau[sent] / self.tau_max[sent]) ** 2))
        return -error - self.effort_weight * effort


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="auvswarm.gym:FormationEnv")
