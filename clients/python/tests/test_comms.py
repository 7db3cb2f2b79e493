"""The scenario's acoustic ``comms`` section through the client: the summary's channel
figures, the snapshot's links, the refusal of a value out of range, and the parent message's
age in the controller's observation and the environment's ``info``."""

from __future__ import annotations

import numpy as np
import pytest

import auvswarm
from auvswarm import Observation
from auvswarm.gym import FormationEnv

#: The EvoLogics preset, each node's state message every second in TDMA slots (1/6 s each,
#: longer than a packet's 0.09 s on the water).
ACOUSTIC = {"model": "acoustic", "preset": "evologics-s2c-18-34",
            "messages": {"trigger": "periodic", "period_s": 1.0, "tdma": True}, "stale_s": 3.0}


def _acoustic(scenario, duration_s, **fields):
    doc = scenario(duration_s, **fields)
    doc["events"] = []
    doc["comms"] = dict(ACOUSTIC)
    return doc


def test_an_acoustic_run_reports_its_channel_and_an_ideal_one_does_not(client, scenario):
    sid = client.create_session(scenario=_acoustic(scenario, 3), mode="fast")["id"]
    client.wait(sid, timeout=60)
    comms = client.summary(sid)["comms"]
    assert comms["model"] == "acoustic" and comms["packet_bytes"] == 54
    # 4800 bit/s: one 54-byte packet occupies its sender 8 · 54 / 4800 = 0.09 s.
    assert comms["transmit_s"] == pytest.approx(0.09)
    assert comms["delivered"] > 0
    assert comms["delivered"] + sum(comms["dropped"].values()) <= comms["sent"]
    assert [n["id"] for n in comms["nodes"]] == [0, 1, 2, 3, 4, 5]
    assert {(link["from"], link["to"]) for link in comms["links"]} == {
        (a, b) for a in range(6) for b in range(6) if a != b}
    ages = {f["id"]: f["message_age_max_s"] for f in comms["followers"]}
    assert sorted(ages) == [1, 2, 3, 4, 5]
    assert all(0.0 <= age < ACOUSTIC["stale_s"] for age in ages.values()), ages
    links = client.state(sid)["comms"]["links"]
    assert len(links) == 15 and all(link["up"] for link in links), links
    # Every telemetry row in formation carries the age of the parent message it used; the
    # largest per follower is the summary's.
    cols = client.telemetry(sid)
    assert cols["message_age_s"].shape == cols["t"].shape
    for vehicle, age in ages.items():
        mine = cols["message_age_s"][(cols["vehicle"] == vehicle) & cols["active"]]
        assert mine.size > 0 and np.all(np.isfinite(mine))
        assert mine.max() == pytest.approx(age, abs=1e-12)
    client.delete_session(sid)

    ideal = client.create_session(scenario=scenario(0.5), mode="fast")["id"]
    client.wait(ideal, timeout=60)
    assert "comms" not in client.summary(ideal)
    assert "comms" not in client.state(ideal)
    assert np.all(np.isnan(client.telemetry(ideal)["message_age_s"]))
    client.delete_session(ideal)


def test_a_loss_probability_out_of_range_is_refused_naming_the_field(client, scenario):
    doc = _acoustic(scenario, 1)
    doc["comms"]["burst"] = {"p_good_to_bad": 0.1, "p_bad_to_good": 0.2, "loss_bad": 1.5}
    with pytest.raises(auvswarm.ApiError) as refused:
        client.create_session(scenario=doc, mode="fast")
    assert (refused.value.status, refused.value.code) == (422, "invalid_input")
    assert "scenario.comms.burst.loss_bad" in str(refused.value)
    assert "between 0 and 1" in str(refused.value)


def test_the_observation_carries_the_parent_messages_age(client, scenario):
    doc = _acoustic(scenario, 3, external=[2], timeout_ms=20_000)
    sid = client.create_session(scenario=doc, mode="fast")["id"]
    ages = []
    with client.controller(sid) as ctl:
        obs = ctl.recv()
        while isinstance(obs, Observation) and len(ages) < 250:
            ages.append(obs.followers[2].parent_message_age_s)
            obs = ctl.step({2: np.zeros(6)})
    client.delete_session(sid)
    assert len(ages) == 250 and all(a is not None for a in ages)
    ages = np.array(ages)
    steps = np.diff(ages)
    # Between two messages the held one ages by one sample (Ts = 0.01 s); a new message
    # brings it back down, at least twice in 2.5 s of one-second periods.
    assert np.all(ages >= 0.0) and np.all(ages < ACOUSTIC["stale_s"])
    assert np.count_nonzero(np.isclose(steps, 0.01)) > 200
    assert np.count_nonzero(steps < 0) >= 2


def test_the_environment_reports_the_message_age_in_info(server, client, scenario):
    doc = _acoustic(scenario, 1)
    env = FormationEnv(client=client, scenario=doc, followers=[2, 4])
    try:
        obs, info = env.reset(seed=1)
        assert obs in env.observation_space
        assert sorted(info["message_age_s"]) == [2, 4]
        assert all(age >= 0.0 for age in info["message_age_s"].values())
    finally:
        env.close()
    ideal = FormationEnv(client=client, scenario=scenario(1), followers=[2])
    try:
        _, info = ideal.reset(seed=1)
        assert "message_age_s" not in info
    finally:
        ideal.close()
