"""The external controller connection: ``GET /v1/sessions/{id}/controller`` as a WebSocket,
with the server's frames (hello, observation, error, timeout, end) as Python objects and the
observations' vectors as numpy arrays.

In lockstep mode (a ``fast`` session) the simulation waits at each control instant for the
reply to its observation, so a loop of :meth:`Controller.step` drives it sample by sample::

    with client.controller(session_id) as ctl:
        obs = ctl.recv()
        while isinstance(obs, Observation):
            obs = ctl.step({fid: my_law(f) for fid, f in obs.followers.items()})
        print(ctl.end)
"""

from __future__ import annotations

import inspect
import json
import math
import socket
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping, Union
from urllib.parse import quote, urlsplit

import numpy as np
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from .errors import ApiError, ControllerError, ProtocolError

#: Largest frame the client accepts: an observation of many followers is large.
MAX_FRAME_BYTES = 64 * 1024 * 1024
#: The server's limit on ``steps`` in a reply.
MAX_REPLY_STEPS = 100_000
# websockets 17 deprecates a connection used outside a `with` block unless asked for by
# `legacy=True`, which the older releases (12 on) do not take: they behave so already.
_CONNECT_OPTIONS = {"legacy": True} if "legacy" in inspect.signature(connect).parameters else {}


def _age(value: Any) -> float | None:
    # The key is absent on the ideal channel; the server never sends null for it.
    return None if value is None else float(value)


def _vec(values: Any) -> np.ndarray:
    return np.array(values, dtype=np.float64)


@dataclass(frozen=True)
class FollowerInfo:
    """An external follower as the ``hello`` frame describes it."""

    id: int
    period_samples: int
    timeout_ms: int
    on_timeout: str
    tau_max: np.ndarray

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "FollowerInfo":
        """Decodes one entry of ``hello.followers``."""
        return cls(int(data["id"]), int(data["period_samples"]), int(data["timeout_ms"]),
                   str(data["on_timeout"]), _vec(data["tau_max"]))


@dataclass(frozen=True)
class Hello:
    """The first frame: the session, its mode (``lockstep`` or ``realtime``), the sample time
    and the external followers."""

    session: str
    mode: str
    ts_s: float
    followers: list[FollowerInfo]
    step: int
    total_steps: int
    raw: dict[str, Any] = field(repr=False)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "Hello":
        """Decodes a ``hello`` frame."""
        return cls(str(data["session"]), str(data["mode"]), float(data["ts_s"]),
                   [FollowerInfo.from_json(f) for f in data["followers"]], int(data["step"]),
                   int(data["total_steps"]), data)


@dataclass(frozen=True)
class FollowerObservation:
    """One external follower at a control instant. Poses and rates are earth frame (NED; x, y,
    z in m, φ, θ, ψ in rad); ``nu`` and the commands are body frame."""

    id: int
    #: True pose η.
    eta: np.ndarray
    #: Body velocity ν: u, v, w (m/s), p, q, r (rad/s).
    nu: np.ndarray
    #: The slot's desired pose, rate and acceleration.
    reference_eta: np.ndarray
    reference_eta_dot: np.ndarray
    reference_eta_ddot: np.ndarray
    #: Parent id (0 = virtual leader), its pose and rate estimate.
    parent_id: int
    parent_eta: np.ndarray
    parent_eta_dot: np.ndarray
    #: Formation error z₁ (paper eq. 15) and velocity error z₂ (eq. 16).
    z1: np.ndarray
    z2: np.ndarray
    #: Prescribed-performance bound ρ and the bounds on z₁: lower < z₁ < upper must hold.
    rho: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    #: Observer estimates: earth-frame rate x̂₂ and lumped disturbance D̂l.
    x2_hat: np.ndarray
    dl_hat: np.ndarray
    #: The actuator fault last applied (health 1 and bias 0 when healthy).
    health: np.ndarray
    bias: np.ndarray
    #: Actuator limits and the command now held, N and N·m, body frame.
    tau_max: np.ndarray
    tau_held: np.ndarray
    #: Over an acoustic channel, the age of the parent message ``parent_eta`` and
    #: ``parent_eta_dot`` come from, s; None on the ideal channel (they are the parent's own).
    parent_message_age_s: float | None = None

    @classmethod
    def from_json(cls, follower_id: int, data: Mapping[str, Any]) -> "FollowerObservation":
        """Decodes one entry of ``observation.followers``."""
        ref, parent = data["reference"], data["parent"]
        est, faults = data["estimate"], data["faults"]
        return cls(
            follower_id, _vec(data["eta"]), _vec(data["nu"]), _vec(ref["eta"]),
            _vec(ref["eta_dot"]), _vec(ref["eta_ddot"]), int(parent["id"]), _vec(parent["eta"]),
            _vec(parent["eta_dot"]), _vec(data["z1"]), _vec(data["z2"]), _vec(data["rho"]),
            _vec(data["lower"]), _vec(data["upper"]), _vec(est["x2_hat"]), _vec(est["dl_hat"]),
            _vec(faults["health"]), _vec(faults["bias"]), _vec(data["tau_max"]),
            _vec(data["tau_held"]), _age(parent.get("message_age_s")))

    @property
    def bound_violated(self) -> bool:
        """z₁ is outside (lower, upper) on some channel."""
        return bool(np.any(self.z1 <= self.lower) or np.any(self.z1 >= self.upper))


@dataclass(frozen=True)
class Observation:
    """A control instant: the server waits (lockstep) for the reply to ``seq``. ``followers``
    holds the external followers in formation that are due at this instant."""

    seq: int
    t: float
    step: int
    #: The server's own compute time for the samples since the previous observation, µs.
    compute_us: float
    followers: dict[int, FollowerObservation]
    raw: dict[str, Any] = field(repr=False)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "Observation":
        """Decodes an ``observation`` frame."""
        followers = {int(k): FollowerObservation.from_json(int(k), v)
                     for k, v in data["followers"].items()}
        return cls(int(data["seq"]), float(data["t"]), int(data["step"]),
                   float(data.get("compute_us", math.nan)), followers, data)


@dataclass(frozen=True)
class End:
    """The run ended (``state`` ``finished``, or ``failed`` with the ``reason``) or the session
    was deleted (``deleted``)."""

    state: str
    step: int
    t: float
    reason: str | None

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "End":
        """Decodes an ``end`` frame."""
        return cls(str(data["state"]), int(data["step"]), float(data["t"]), data.get("reason"))


@dataclass(frozen=True)
class Timeout:
    """The server waited ``timeout_ms`` for the reply to ``seq`` and moved on, applying
    ``policy`` (``hold``, ``zero`` or ``fail``): one name, or follower id → name when the
    server names it per follower."""

    seq: int
    policy: str | dict[int, str]

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "Timeout":
        """Decodes a ``timeout`` frame."""
        policy = data.get("policy")
        if isinstance(policy, Mapping):
            return cls(int(data["seq"]), {int(k): str(v) for k, v in policy.items()})
        return cls(int(data["seq"]), str(policy))


Frame = Union[Observation, End]


def _controller_url(base_url: str, session_id: str) -> str:
    parts = urlsplit(base_url)
    scheme = {"http": "ws", "https": "wss", "ws": "ws", "wss": "wss"}.get(parts.scheme)
    if scheme is None:
        raise ValueError(f"base_url must be http(s):// or ws(s)://, got {base_url!r}")
    path = parts.path.rstrip("/") + f"/v1/sessions/{quote(session_id, safe='')}/controller"
    return f"{scheme}://{parts.netloc}{path}"


def _command(tau: Any, follower_id: Any) -> list[float]:
    values = np.asarray(tau, dtype=np.float64)
    if values.shape != (6,):
        raise ValueError(f"tau.{follower_id}: expected 6 numbers, got shape {values.shape}")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"tau.{follower_id}: every number must be finite, got {values.tolist()}")
    return values.tolist()


class Controller:
    """The controller lease of one session (one per session; it ends when this closes).

    Opening it reads the ``hello`` frame (:attr:`hello`). :meth:`recv` returns the next
    :class:`Observation`, or the :class:`End` once the run is over; :meth:`reply` answers the
    outstanding observation with body-frame commands ``{follower id: [6]}`` and optionally
    ``steps`` (apply, then hold for that many control instants); :meth:`step` is both.
    A refused reply raises :class:`ControllerError` and leaves the observation outstanding.
    A refusal before the upgrade (unknown session 404, no external follower, ended session
    or lease held 409) raises :class:`ApiError`.

    ``recv_timeout`` (s) bounds each wait for a frame (``TimeoutError``); by default there is
    none, since a session may rightly send nothing for long (its followers out of formation,
    a slow real-time run) and a dead server is caught by the socket's keepalive pings.
    """

    def __init__(self, base_url: str, session_id: str, token: str | None = None,
                 open_timeout: float = 10.0, recv_timeout: float | None = None) -> None:
        self.url = _controller_url(base_url, session_id)
        self.recv_timeout = recv_timeout
        #: The outstanding observation (the one a reply answers), if any.
        self.pending: Observation | None = None
        # The observation a reply was sent for, until the server answers it: an error frame
        # puts it back as outstanding.
        self._answered: Observation | None = None
        #: The ``end`` frame once received.
        self.end: End | None = None
        #: Every ``timeout`` frame received, oldest first.
        self.timeouts: list[Timeout] = []
        #: ``error`` frames that answered replies already superseded (after a timeout).
        self.stale_errors: list[ControllerError] = []
        headers = {"Authorization": f"Bearer {token}"} if token else None
        parts = urlsplit(self.url)
        port = parts.port or (443 if parts.scheme == "wss" else 80)
        sock = socket.create_connection((parts.hostname, port), timeout=open_timeout)
        # One small frame each way per control instant: without this, Nagle's algorithm
        # holds a reply back waiting for the previous frame's acknowledgement.
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            self._ws = connect(self.url, sock=sock, additional_headers=headers,
                               open_timeout=open_timeout, max_size=MAX_FRAME_BYTES,
                               compression=None, **_CONNECT_OPTIONS)
        except InvalidStatus as exc:
            sock.close()
            response = exc.response
            raise ApiError.from_body(response.status_code, response.body or b"") from None
        except BaseException:
            sock.close()
            raise
        first = self._recv_json(open_timeout)
        if first.get("type") != "hello":
            self._ws.close()
            raise ProtocolError(f"expected a hello frame first, got {first!r}")
        #: The ``hello`` frame.
        self.hello = Hello.from_json(first)

    # --- frames -------------------------------------------------------------------------

    def _recv_json(self, timeout: float | None) -> dict[str, Any]:
        try:
            text = self._ws.recv(timeout=timeout)
        except TimeoutError:
            raise TimeoutError(f"no frame from the server within {timeout} s") from None
        data = json.loads(text)
        if not isinstance(data, dict):
            raise ProtocolError(f"expected a JSON object, got {text[:200]!r}")
        return data

    def recv(self, timeout: float | None = None) -> Frame:
        """The next observation, or the end of the run. Records ``timeout`` frames in
        :attr:`timeouts`; raises :class:`ControllerError` on an ``error`` frame."""
        if self.end is not None:
            return self.end
        wait = self.recv_timeout if timeout is None else timeout
        while True:
            try:
                data = self._recv_json(wait)
            except ConnectionClosed as exc:
                raise ProtocolError(f"the server closed the controller socket ({exc})") from None
            kind = data.get("type")
            if kind == "observation":
                self.pending = Observation.from_json(data)
                self._answered = None
                return self.pending
            if kind == "end":
                self.pending = self._answered = None
                self.end = End.from_json(data)
                return self.end
            if kind == "timeout":
                self.timeouts.append(Timeout.from_json(data))
                for name in ("pending", "_answered"):
                    obs = getattr(self, name)
                    if obs is not None and obs.seq == int(data["seq"]):
                        setattr(self, name, None)
                continue
            if kind == "error":
                error = data.get("error") or {}
                seq = data.get("seq")
                refused = ControllerError(seq, str(error.get("code", "unknown")),
                                          str(error.get("message", "")))
                if seq is not None and any(t.seq == seq for t in self.timeouts):
                    # The answer to a reply the server had already given up on.
                    self.stale_errors.append(refused)
                    continue
                if self._answered is not None:
                    self.pending, self._answered = self._answered, None
                raise refused
            raise ProtocolError(f"unexpected frame {data!r}")

    def reply(self, tau: Mapping[Any, Any] | None = None, steps: int | None = None,
              seq: int | None = None) -> None:
        """Answers observation ``seq`` (default: the outstanding one) with commands
        ``{follower id: [6]}`` (body frame, N and N·m; followers left out keep theirs) and,
        with ``steps``, holds them for that many control instants before the next
        observation."""
        if seq is None:
            if self.pending is None:
                raise ProtocolError("no observation is outstanding: call recv() first")
            seq = self.pending.seq
        body: dict[str, Any] = {"seq": seq}
        if tau is not None:
            body["tau"] = {str(int(k)): _command(v, k) for k, v in tau.items()}
        if steps is not None:
            if not 1 <= int(steps) <= MAX_REPLY_STEPS:
                raise ValueError(f"steps: must be between 1 and {MAX_REPLY_STEPS} (got {steps})")
            body["steps"] = int(steps)
        self._send(json.dumps(body, separators=(",", ":")))
        if self.pending is not None and self.pending.seq == seq:
            self._answered, self.pending = self.pending, None

    def step(self, tau: Mapping[Any, Any] | None = None, steps: int | None = None) -> Frame:
        """Replies to the outstanding observation and returns the next one (or the end)."""
        self.reply(tau, steps)
        return self.recv()

    def send_raw(self, frame: str | Mapping[str, Any]) -> None:
        """Sends a frame as it stands (text, or an object as JSON), unchecked; the outstanding
        observation stays outstanding until the server answers with the next one."""
        self._send(frame if isinstance(frame, str) else json.dumps(frame))

    def _send(self, text: str) -> None:
        try:
            self._ws.send(text)
        except ConnectionClosed:
            # The run ended (a real-time run need not wait for this reply) and the server
            # closed: its end frame is still queued, and recv() returns it.
            pass

    def __iter__(self) -> Iterator[Observation]:
        """Observations until the end; reply to each (:meth:`reply`, or :meth:`step`, whose
        observation is the next one yielded) before the loop goes on."""
        while True:
            frame = self.pending if self.pending is not None else self.recv()
            if isinstance(frame, End):
                return
            yield frame
            if self.pending is frame:
                raise ProtocolError("reply() to each observation before asking for the next")

    def close(self) -> None:
        """Closes the socket, which ends the lease."""
        self._ws.close()

    def __enter__(self) -> "Controller":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
