"""The server against ``docs/link.md``: a client written from the document alone drives it.

``tests/validate/link/doc_client.py`` is that client (standard library only; nothing from
``trajbench.validate.link``). The first tests check that its layouts and constants are the
document's tables, cell by cell; the others check the document's promises on the wire, each
against what the client sees: sizes, fields, answers, refusals, limits, timing rules, the
watchdog's tick, STOP. Lock-step where the answer must be exact; real time (with a generous
buffer and watchdog, for a loaded machine) where timing is the point.
"""

from __future__ import annotations

import contextlib
import math
import re
import secrets
import struct
import time
from collections.abc import Iterator

import numpy as np
import pytest

from tests.helpers import REPO
from tests.validate.link.cases import KEY, running_server
from tests.validate.link.doc_client import (
    ACK,
    COUNTERS,
    FLAGS,
    HELLO,
    JOINTS,
    LAYOUTS,
    MAX_AHEAD_S,
    NO_JOINT,
    RATE_RTOL,
    REFUSALS,
    SETPOINT,
    SIZES,
    STATE,
    STATUS,
    STOP,
    VERSION,
    DocClient,
    Received,
    flag,
    parse,
)
from trajbench.validate.link.proxy import FaultProxy, Faults

DOC = REPO / "docs" / "link.md"

PERIOD_S = 0.01
"""The stream period of these tests [s] (100 Hz)."""

PERIOD_NS = 10_000_000

HOME_DEG = (-10.0, -20.0, 40.0, 0.0)
"""The robot's start posture in these tests [deg]."""

BUFFER_S = 0.2
"""Jitter buffer of the real-time tests [s]: a test process descheduled for less than this still
sends on time."""

WATCHDOG_S = 0.5
"""Watchdog of the real-time tests that are not about it [s]."""

REST_SPEED = math.radians(1.0)
"""Encoder speed [rad/s] below which the arm counts as stopped."""

STOP_TRACKING = math.radians(0.5)
"""How far [rad] the pneumatic arm may end from where the reference of a stop comes to rest
(measured 0.35 deg during a stop from 74 deg/s, docs/link.md §8)."""


def _doc() -> str:
    return DOC.read_text(encoding="utf-8")


def _tables() -> dict[str, list[list[str]]]:
    """Every packet table of §2 by name (Header, HELLO, ...): its rows of cells."""
    text = _doc()
    section = text[text.index("## 2. Packets") : text.index("## 3. Authentication")]
    out: dict[str, list[list[str]]] = {}
    for match in re.finditer(r"^### (\w+)[^\n]*\n\n((?:\|[^\n]*\n)+)", section, re.M):
        rows = [[c.strip() for c in ln.strip().strip("|").split("|")]
                for ln in match.group(2).splitlines()[2:]]  # fmt: skip
        out[match.group(1)] = rows
    return out


def _deg(values) -> np.ndarray:
    return np.rad2deg(np.asarray(values, dtype=float))


# ------------------------------------------------------------ the client is the document's


def test_the_layouts_are_the_documents_tables() -> None:
    tables = _tables()
    assert set(tables) == set(LAYOUTS), sorted(tables)
    for name, rows in LAYOUTS.items():
        doc_rows = tables[name]
        if name != "Header":
            assert doc_rows[0][:3] == ["0", "32", "header"], f"{name} starts with the header"
            doc_rows = doc_rows[1:]
        assert [(int(r[0]), int(r[1]), r[2]) for r in doc_rows] == [r[:3] for r in rows], name
        end = 32 if name == "Header" else rows[-1][0] + rows[-1][1]
        if name != "Header":
            assert end == SIZES[name], f"{name} is {end} bytes"
            heading = re.search(rf"^### {name} \([^)]*\), (\d+) bytes", _doc(), re.M)
            assert heading and int(heading.group(1)) == SIZES[name], name
        offsets = [r[0] for r in rows]
        assert all(a + s == b for (a, s, _, _), b in zip(rows, offsets[1:], strict=False)), name


def test_the_constants_are_the_documents() -> None:
    text = _doc()
    flag_rows = {m.group(2): int(m.group(1))
                 for m in re.finditer(r"^\| (\d+) \| (\w+) \|", text, re.M)}  # fmt: skip
    assert {n: flag_rows[n] for n in FLAGS} == FLAGS
    codes = re.search(r"\*\*Refusal codes\*\* \(uint8\): (.*?)\n\n", text, re.S).group(1)
    assert {n: int(c) for c, n in re.findall(r"(\d) (\w+)", codes)} == REFUSALS
    status = re.search(r"status: (0 OK.*?) \|", text).group(1)
    assert {n: int(c) for c, n in re.findall(r"(\d) (\w+)", status)} == STATUS
    counters = re.search(r"\*\*Counters\*\* \(uint32\[7\].*?\): (.*?) \(trips\)", text, re.S)
    names = re.sub(r"\([^)]*\)", "", re.sub(r"\s+", " ", counters.group(1))).split(",")
    assert tuple(n.strip() for n in names) == COUNTERS
    types = re.search(r"type: (1 HELLO.*?) \|", text).group(1)
    assert re.findall(r"(\d) (\w+)", types) == [
        (str(HELLO), "HELLO"), (str(ACK), "ACK"), (str(SETPOINT), "SETPOINT"),
        (str(STATE), "STATE"), (str(STOP), "STOP"),
    ]  # fmt: skip
    assert f"version = {VERSION}" in text and "1e-6 × the server's" in text
    assert f"buffer + P + {MAX_AHEAD_S * 1e3:g} ms" in text


def _documented_limits() -> dict[str, np.ndarray]:
    """The default profile's limits table of §7 [deg, deg/s, deg/s^2], each shape (4,)."""
    text = _doc()
    block = text[text.index("### The limits, in every ACK") : text.index("## 8. The watchdog")]
    rows = [r for r in re.findall(r"^\| J\d [^\n]*$", block, re.M)]
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]

    def number(cell: str) -> float:
        return float(re.match(r"[−-]?[\d.]+", cell).group(0).replace("−", "-"))

    return {name: np.array([number(c[i]) for c in cells])
            for i, name in ((1, "q_min"), (2, "q_max"), (3, "v_max"), (4, "v_accepted"),
                            (5, "stop_decel"))}  # fmt: skip


# ------------------------------------------------------------------------- the wire


@contextlib.contextmanager
def _robot(*, lockstep: bool = True, home_deg=HOME_DEG, **kwargs) -> Iterator[tuple]:
    """A server and a document client of it with an open session (ACK in the tuple)."""
    with (
        running_server(lockstep=lockstep, home=np.deg2rad(home_deg), **kwargs) as server,
        DocClient(server.address, KEY) as client,
    ):
        ack = client.hello(100.0)
        yield server, client, ack


def test_handshake_and_answers_are_the_documented_ones() -> None:
    with _robot(home_deg=HOME_DEG) as (_, client, ack):
        assert ack["size"] == SIZES["ACK"] and ack["head"]["seq"] == 1
        assert ack["status"] == STATUS["OK"] and ack["head"]["session"] != 0
        assert ack["rate_hz"] == 100.0 and ack["flags"] & 1, "LOCKSTEP"
        assert (ack["watchdog_ns"], ack["buffer_ns"]) == (50_000_000, 0)
        np.testing.assert_allclose(_deg(ack["q"]), HOME_DEG, atol=1e-9)
        q = ack["q"]
        for k in range(1, 6):
            seq = client.setpoint(q)
            r = client.reply(seq)
            b = r.body
            assert r.head["seq"] == k + 1, "states count from 2"
            assert (b["ack_seq"], b["applied_seq"], b["t_echo_ns"]) == (
                seq,
                seq,
                client.sent_t_ns[seq],
            )
            assert (b["t_sim_ns"], b["t_applied_ns"]) == (k * PERIOD_NS, (k - 1) * PERIOD_NS)
            assert r.has("ACTIVE", "LOCKSTEP") and not r.has("REFUSED")
            assert (b["refusal"], b["refusal_joint"]) == (REFUSALS["NONE"], NO_JOINT)
            assert b["session_rx"] == k
        assert b["counters"][COUNTERS.index("applied")] == 5


def test_the_ack_carries_the_documented_limits() -> None:
    doc = _documented_limits()
    with _robot() as (_, _, ack):
        for name in ("q_min", "q_max", "v_max", "stop_decel"):
            np.testing.assert_allclose(_deg(ack[name]), doc[name], rtol=1e-12, atol=1e-9,
                                       err_msg=name)  # fmt: skip
        np.testing.assert_allclose(_deg(ack["v_max"]) * (1 + ack["v_rtol"]), doc["v_accepted"],
                                   rtol=1e-12)  # fmt: skip
        assert (ack["q_atol"], ack["v_rtol"]) == (1e-6, 0.02)


@pytest.mark.parametrize(
    ("kw", "rate", "status"),
    [
        ({}, 100.0 * (1 + 2 * RATE_RTOL), "BAD_RATE"),
        ({}, 100.0 * (1 + 0.5 * RATE_RTOL), "OK"),
        ({"version": 1}, 100.0, "BAD_VERSION"),
        ({"joints": 3}, 100.0, "BAD_JOINTS"),
    ],
)
def test_hello_answers(kw, rate, status) -> None:
    """§4.2: every ACK has seq 1 and echoes the nonce; a refused one has session 0."""
    with running_server(lockstep=True) as server, DocClient(server.address, KEY) as client:
        ack = client.hello(rate, **kw)
    assert ack["status"] == STATUS[status]
    if status != "OK":
        assert (ack["head"]["seq"], ack["head"]["session"]) == (1, 0)
        assert ack["size"] == SIZES["ACK"], "a refused ACK is a full ACK of this version"


def test_busy_while_another_session_is_alive() -> None:
    with _robot() as (server, first, ack):
        first.reply(first.setpoint(ack["q"]))
        with DocClient(server.address, KEY) as second:
            assert second.hello(100.0)["status"] == STATUS["BUSY"]


def _with_joint(values, joint: int, value: float) -> tuple:
    out = list(values)
    out[joint] = value
    return tuple(out)


@pytest.mark.parametrize("joint", range(JOINTS))
def test_range_of_motion_is_enforced_as_documented(joint) -> None:
    """At the upper end (home there): q_max + q_atol / 2 is taken, q_max + 2 q_atol refused
    RANGE with the joint (and the session halted: a new HELLO for the next case)."""
    rom_max = _documented_limits()["q_max"]
    home = _with_joint(HOME_DEG, joint, float(rom_max[joint]))
    with _robot(home_deg=home) as (_, client, ack):
        top, atol = ack["q_max"][joint], ack["q_atol"]
        inside = client.setpoint(_with_joint(ack["q"], joint, top + 0.5 * atol))
        assert client.reply(inside).body["refusal"] == REFUSALS["NONE"]
        outside = client.setpoint(_with_joint(ack["q"], joint, top + 2 * atol))
        b = client.reply(outside).body
        assert (b["refusal"], b["refusal_joint"]) == (REFUSALS["RANGE"], joint)


@pytest.mark.parametrize(
    ("field", "code"), [("qd", "VELOCITY"), ("step", "SEGMENT_SPEED"), ("nan", "NOT_FINITE")]
)
def test_speed_checks_are_the_documented_ones(field, code) -> None:
    """V_max (1 + v_rtol): a setpoint velocity just below is taken, just above refused VELOCITY;
    a step d from rest with zero velocities peaks at 1.5 d / P (§7), taken just below V_max
    (1 + v_rtol), refused SEGMENT_SPEED just above."""
    for scale, expected in ((0.999, "NONE"), (1.001, code)):
        with _robot() as (_, client, ack):
            joint = 2
            limit = ack["v_max"][joint] * (1 + ack["v_rtol"]) * scale
            q, qd = ack["q"], (0.0,) * JOINTS
            if field == "qd":
                qd = _with_joint(qd, joint, limit)
            elif field == "step":
                q = _with_joint(q, joint, q[joint] + limit * PERIOD_S / 1.5)
            elif scale > 1:
                q = _with_joint(q, joint, math.nan)
            b = client.reply(client.setpoint(q, qd)).body
            assert b["refusal"] == REFUSALS[expected], (field, scale)
            if expected != "NONE":
                assert b["refusal_joint"] == joint


def _ramp(ack: dict, k: int, speed_deg: float = 18.7, ramp: int = 20) -> tuple:
    """Setpoint k of a J1 motion from the ACK's q: constant acceleration to ``speed_deg`` over
    ``ramp`` periods, then cruise."""
    v, t, t_ramp = math.radians(speed_deg), k * PERIOD_S, ramp * PERIOD_S
    if k <= ramp:
        x, vk = 0.5 * v * t * t / t_ramp, v * t / t_ramp
    else:
        x, vk = v * (t - 0.5 * t_ramp), v
    return _with_joint(ack["q"], 0, ack["q"][0] + x), _with_joint((0.0,) * JOINTS, 0, vk)


def _check_halted_stop(client: DocClient, refused: int, ack: dict, before: Received) -> None:
    """After a refusal in motion: every later setpoint refused LATCHED, nothing applied after
    the refused one; the states go HALTED, STOPPING, then HOLDING; the arm comes to rest near
    where a stop at ``stop_decel`` from the speed at the refusal ends."""
    later = [r for r in client.states if r.has("REPLY") and r.body["ack_seq"] > refused]
    assert later and {r.body["refusal"] for r in later} == {REFUSALS["LATCHED"]}
    assert all(r.has("REFUSED") for r in later)
    assert max(r.body["applied_seq"] for r in client.states) < refused
    after = [r for r in client.states if r.head["seq"] > before.head["seq"]]
    halted = [r for r in after if r.has("HALTED")]
    assert halted and not any(r.has("ACTIVE") for r in halted)
    assert any(r.has("STOPPING") for r in halted) and halted[-1].has("HOLDING")
    last = halted[-1].body
    assert max(abs(v) for v in last["qd"]) < REST_SPEED
    v0, a = before.body["qd"][0], ack["stop_decel"][0]
    expected = before.body["q"][0] + math.copysign(v0 * v0 / (2 * a), v0)
    assert abs(last["q"][0] - expected) < STOP_TRACKING + abs(v0) * 2 * PERIOD_S


def test_refusal_in_motion_halts_the_session_lockstep() -> None:
    with _robot(watchdog_s=2.0) as (_, client, ack):
        for k in range(1, 41):
            before = client.reply(client.setpoint(*_ramp(ack, k)))
        q, qd = _ramp(ack, 41)
        refused = client.setpoint(_with_joint(q, 2, ack["q_max"][2] + math.radians(1.0)), qd)
        b = client.reply(refused).body
        assert (b["refusal"], b["refusal_joint"]) == (REFUSALS["RANGE"], 2)
        for k in range(42, 142):  # the motion goes on for a second: the robot must not follow
            client.reply(client.setpoint(*_ramp(ack, k)))
        _check_halted_stop(client, refused, ack, before)


def _stream(client: DocClient, setpoints: list, t0: float | None = None, first: int = 1) -> None:
    """Real time: setpoint k of ``setpoints`` leaves at t0 + (k - 1) P, reading states."""
    t0 = time.monotonic() if t0 is None else t0
    for i, (q, qd) in enumerate(setpoints):
        client.until(t0 + i * PERIOD_S)
        client.setpoint(q, qd, seq=first + i)


def test_refusal_in_motion_halts_the_session_in_real_time() -> None:
    with _robot(lockstep=False, watchdog_s=WATCHDOG_S, buffer_s=BUFFER_S) as (_, client, ack):
        setpoints = [_ramp(ack, k) for k in range(1, 142)]
        q, qd = setpoints[40]
        setpoints[40] = (_with_joint(q, 2, ack["q_max"][2] + math.radians(1.0)), qd)
        _stream(client, setpoints)
        client.until(time.monotonic() + 0.8)
    b = client.replies(41)[0].body
    assert (b["refusal"], b["refusal_joint"]) == (REFUSALS["RANGE"], 2)
    moving = [r for r in client.states if r.body["applied_seq"] and not r.has("HALTED")]
    before = max(moving, key=lambda r: r.head["seq"])  # the last reading before the stop
    _check_halted_stop(client, 41, ack, before)


def test_a_refusal_is_the_answer_to_its_setpoint_in_real_time() -> None:
    """A 5 deg jump at rest: its one REPLY says SEGMENT_SPEED; no REPLY says it was taken."""
    with _robot(lockstep=False, watchdog_s=WATCHDOG_S, buffer_s=BUFFER_S) as (_, client, ack):
        jump = _with_joint(ack["q"], 1, ack["q"][1] + math.radians(5.0))
        zero = (0.0,) * JOINTS
        _stream(client, [(ack["q"], zero)] * 5 + [(jump, zero)])
        client.until(time.monotonic() + 0.5)
    assert [r.body["refusal"] for r in client.replies(6)] == [REFUSALS["SEGMENT_SPEED"]]
    assert client.replies(6)[0].body["refusal_joint"] == 1
    assert all([r.body["refusal"] for r in client.replies(k)] == [0] for k in range(1, 6))


def test_a_stray_number_does_not_lock_the_client_out() -> None:
    """§4.4: one setpoint numbered 5 ahead, inside the lead (§5: taken for its own tick); the
    client's correctly timed setpoints are all taken, but the one whose number the stray took."""
    with _robot(lockstep=False, watchdog_s=WATCHDOG_S, buffer_s=BUFFER_S) as (_, client, ack):
        zero, t0 = (0.0,) * JOINTS, time.monotonic()
        _stream(client, [(ack["q"], zero)] * 20, t0)
        client.send(client.setpoint_bytes(25, ack["q"], zero))
        _stream(client, [(ack["q"], zero)] * 60, t0 + 20 * PERIOD_S, first=21)
        client.until(time.monotonic() + 0.5)
    answered = {r.body["ack_seq"] for r in client.states if r.has("REPLY")}
    assert set(range(1, 81)) - answered == set(), "every own setpoint answered"
    assert [r.body["refusal"] for r in client.replies(25)] == [0], "the stray, once"
    last = client.states[-1].body
    assert last["counters"][COUNTERS.index("replayed")] == 1, "the client's own 25"
    assert last["counters"][COUNTERS.index("watchdog")] == 0
    assert last["counters"][COUNTERS.index("refused")] == 0


def test_watchdog_trips_at_the_documented_tick_and_latches() -> None:
    """§8, from the client's view: the first WATCHDOG state reads the end of the tick that
    begins (floor(W / P) + 1) P after t_applied; then any next number is answered LATCHED."""
    with _robot(lockstep=False, buffer_s=BUFFER_S) as (_, client, ack):
        zero = (0.0,) * JOINTS
        _stream(client, [_ramp(ack, k) for k in range(1, 31)])
        client.until(time.monotonic() + 0.6)
        trip = next(r for r in client.states if r.has("WATCHDOG"))
        w, p = ack["watchdog_ns"], PERIOD_NS
        assert trip.body["t_sim_ns"] - trip.body["t_applied_ns"] == (w // p + 2) * p
        assert not trip.has("ACTIVE")
        seq = client.setpoint(ack["q"], zero)  # the next number, long after its tick
        b = client.reply(seq).body
        assert b["refusal"] == REFUSALS["LATCHED"] and b["flags"] & flag("REFUSED")


def test_stop_runs_the_buffer_and_states_follow_until_rest() -> None:
    """§4.5: STOP right after the last setpoint: all are applied, the STOP is answered, and the
    states go on until one with STOPPED and HOLDING, which reads the last setpoint's tick."""
    n = 60
    with _robot(lockstep=False, watchdog_s=WATCHDOG_S, buffer_s=BUFFER_S) as (_, client, ack):
        start = ack["counters"][COUNTERS.index("applied")]
        _stream(client, [_ramp(ack, k) for k in range(1, n + 1)])
        stop = client.stop()
        end = time.monotonic() + 5.0
        while time.monotonic() < end and not any(r.has("STOPPED", "HOLDING")
                                                 for r in client.states):  # fmt: skip
            client.receive(0.05)
    reply = client.replies(stop)
    assert reply and reply[0].body["refusal"] == 0
    after = [r for r in client.states if r.head["seq"] > reply[0].head["seq"]]
    final = [r for r in after if r.has("STOPPED", "HOLDING")]
    assert final, "a last state, at rest"
    assert any(r.body["applied_seq"] == n for r in after)
    counters = final[0].body["counters"]
    assert counters[COUNTERS.index("applied")] - start == n, "every setpoint in the buffer ran"
    assert final[0].body["session_rx"] == n


def test_replays_are_not_received_setpoints() -> None:
    """session_rx counts each number once, so sent - session_rx (link_lost_up) is >= 0."""
    with _robot() as (_, client, ack):
        copies = [client.setpoint_bytes(k, ack["q"], (0.0,) * JOINTS) for k in range(1, 6)]
        for data in copies + copies[1:]:
            client.send(data)
        client.seq = 5
        b = client.reply(client.setpoint(ack["q"])).body
    assert b["session_rx"] == 6
    assert b["counters"][COUNTERS.index("replayed")] == 4


def test_late_setpoints_are_dropped_silently() -> None:
    """§5: a setpoint that arrives after its tick began is not answered and changes nothing."""
    with _robot(lockstep=False, watchdog_s=WATCHDOG_S, buffer_s=0.02) as (_, client, ack):
        zero = (0.0,) * JOINTS
        _stream(client, [(ack["q"], zero)] * 10)
        client.until(time.monotonic() + 0.2)  # setpoint 11's tick is long past
        client.setpoint(ack["q"], zero)
        late = client.seq
        t0 = time.monotonic()
        _stream(client, [(ack["q"], zero)] * 10, t0, first=late + 1 + round(0.2 / PERIOD_S) + 12)
        client.until(time.monotonic() + 0.3)
    assert not client.replies(late)
    assert client.states[-1].body["counters"][COUNTERS.index("late")] >= 1


def test_the_tag_covers_everything_and_a_bad_one_gets_no_answer() -> None:
    with _robot() as (_, client, ack):
        data = bytearray(client.setpoint_bytes(1, ack["q"], (0.0,) * JOINTS))
        data[40] ^= 1
        client.send(bytes(data))
        assert client.receive(0.3) == []
        seq = client.setpoint(ack["q"])
        assert client.reply(seq).body["counters"][COUNTERS.index("bad_auth")] == 1


def test_struct_formats_cover_the_sizes() -> None:
    """The formats built from the tables have the documented sizes (header + body + tag)."""
    from tests.validate.link.doc_client import struct_format

    head = struct.calcsize(struct_format(LAYOUTS["Header"]))
    assert head == 32
    for name, size in SIZES.items():
        assert head + struct.calcsize(struct_format(LAYOUTS[name])) == size, name


# ------------------------------------------------- STOP and refusals are prompt (§4.5, §5, §7)


def _arrived_by(client: DocClient, r: Received) -> int:
    """An upper bound of the session time [ns] at which a packet answered by ``r`` arrived: the
    session clock starts when the HELLO arrives (§5), after the client first sent it, and the
    packet arrived before its answer came back."""
    return r.recv_ns - client.hello_sent_ns


def _stop_began(client: DocClient, name: str) -> int:
    """Session time [ns] at which the tick that began a stop began, by the first state flagged
    ``name``: states read the end of the last tick run, and that tick is the stop's first (or a
    later one: this is an upper bound)."""
    first = next(r for r in client.states if r.has(name) and r.head["session"] == client.session)
    return first.body["t_sim_ns"] - PERIOD_NS


def _sent_ahead(client: DocClient, setpoints: list, ahead_s: list) -> None:
    """Real time: setpoint k (1, 2, ...) leaves ``ahead_s[k - 1]`` [s] before its slot
    t0 + (k - 1) P."""
    t0 = time.monotonic()
    for k, ((q, qd), ahead) in enumerate(zip(setpoints, ahead_s, strict=True), start=1):
        client.until(t0 + (k - 1) * PERIOD_S - ahead)
        client.setpoint(q, qd, seq=k)


def _until_flags(client: DocClient, *names: str, timeout_s: float = 5.0) -> Received:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        found = [r for r in client.states if r.has(*names) and r.head["session"] == client.session]
        if found:
            return found[0]
        client.receive(0.05)
    raise AssertionError(f"no state with {names}")


def _answers(client: DocClient, seqs: range) -> dict[int, int]:
    """The refusal code of every answer, by seq; each number answered exactly once."""
    out = {}
    for k in seqs:
        replies = client.replies(k)
        assert len(replies) == 1, f"setpoint {k} answered {len(replies)} times"
        out[k] = replies[0].body["refusal"]
    return out


AHEAD_S = 0.06
"""How far ahead of its slot a client sends in the tests of promptness [s]: more than a period,
well inside the lead (MAX_AHEAD_S), with room for a descheduled test process."""


def _ahead_ramp(n_on: int, n: int) -> list[float]:
    """On schedule for the first ``n_on`` setpoints, then ever further ahead, up to AHEAD_S."""
    return [min(AHEAD_S, max(0, k - n_on) * 0.004) for k in range(1, n + 1)]


def test_stop_is_prompt_whatever_the_client_sent_ahead() -> None:
    """§4.5: setpoints 1-30 on schedule, 31-100 sent up to 60 ms ahead (inside the lead), STOP
    right after 100: the stop begins at the latest in the first tick that begins buffer + P
    after the STOP arrived; every setpoint for that tick or later is answered LATCHED (once) and
    never runs; those before it ran."""
    n = 100
    with _robot(lockstep=False, watchdog_s=WATCHDOG_S, buffer_s=BUFFER_S) as (_, client, ack):
        _sent_ahead(client, [_ramp(ack, k) for k in range(1, n + 1)], _ahead_ramp(30, n))
        stop = client.reply(client.stop())
        _until_flags(client, "STOPPED", "HOLDING")
    assert stop.body["refusal"] == REFUSALS["NONE"]
    assert _stop_began(client, "STOPPED") <= _arrived_by(client, stop) + ack["buffer_ns"] + (
        2 * PERIOD_NS
    )
    codes = _answers(client, range(1, n + 1))
    cut = sorted(k for k, c in codes.items() if c == REFUSALS["LATCHED"])
    assert cut and cut == list(range(cut[0], n + 1)), "the setpoints sent ahead are cut"
    assert {codes[k] for k in range(1, cut[0])} == {REFUSALS["NONE"]}
    assert max(r.body["applied_seq"] for r in client.states) == cut[0] - 1


def test_a_refusal_stops_promptly_whatever_the_client_sent_ahead() -> None:
    """§7: setpoints 31-60 sent up to 60 ms ahead, 61 out of range right after 60: the stop
    begins at the latest buffer + P after 61 arrived; the setpoints queued for its tick or later
    are answered LATCHED and never run."""
    with _robot(lockstep=False, watchdog_s=WATCHDOG_S, buffer_s=BUFFER_S) as (_, client, ack):
        setpoints = [_ramp(ack, k) for k in range(1, 62)]
        q, qd = setpoints[60]
        setpoints[60] = (_with_joint(q, 2, ack["q_max"][2] + math.radians(1.0)), qd)
        ahead = _ahead_ramp(30, 61)
        ahead[60] = ahead[59]
        _sent_ahead(client, setpoints, ahead)
        refused = client.reply(61)
        _until_flags(client, "HALTED", "HOLDING")
    assert refused.body["refusal"] == REFUSALS["RANGE"]
    began = _stop_began(client, "HALTED")
    assert began <= _arrived_by(client, refused) + ack["buffer_ns"] + 2 * PERIOD_NS
    codes = _answers(client, range(1, 61))
    cut = sorted(k for k, c in codes.items() if c == REFUSALS["LATCHED"])
    assert cut and cut == list(range(cut[0], 61)), "those queued ahead are cut"
    assert max(r.body["applied_seq"] for r in client.states) == cut[0] - 1


def test_a_setpoint_beyond_the_lead_is_refused_early_and_stops_at_once() -> None:
    """§5, §7: lead_ns = buffer + P + 100 ms in the ACK; setpoints 1-30 on schedule, then 31-80 at
    once: the first that arrives more than lead_ns before its tick is refused EARLY, the session
    halts, and the stop begins at the latest buffer + P after it arrived."""
    with _robot(lockstep=False, watchdog_s=WATCHDOG_S, buffer_s=BUFFER_S) as (_, client, ack):
        assert ack["lead_ns"] == ack["buffer_ns"] + PERIOD_NS + round(MAX_AHEAD_S * 1e9)
        setpoints = [_ramp(ack, k) for k in range(1, 81)]
        _sent_ahead(client, setpoints, [0.0] * 30 + [(k - 30) * PERIOD_S for k in range(31, 81)])
        client.until(time.monotonic() + 0.3)
        _until_flags(client, "HALTED", "HOLDING")
    codes = _answers(client, range(1, 81))
    early = [k for k, c in codes.items() if c == REFUSALS["EARLY"]]
    assert len(early) == 1, codes
    # Setpoint k of the burst arrives (k - 30) P ahead of its slot, the slots buffer + phase
    # before their ticks (phase in [0, P)): beyond lead = buffer + P + 100 ms once
    # (k - 30) P > P + 100 ms - phase.
    ahead_periods = round(MAX_AHEAD_S / PERIOD_S)
    assert 31 + ahead_periods <= early[0] <= 33 + ahead_periods, early
    assert {codes[k] for k in codes if k > early[0]} == {REFUSALS["LATCHED"]}
    refused = client.replies(early[0])[0]
    assert refused.has("REFUSED") and refused.body["refusal_joint"] == NO_JOINT
    began = _stop_began(client, "HALTED")
    assert began <= _arrived_by(client, refused) + ack["buffer_ns"] + 2 * PERIOD_NS


# ------------------------------------------------------------------ sessions (§4.1, §4.2)


def test_a_retried_hello_is_answered_with_the_same_ack() -> None:
    """§4.1: the same HELLO twice, 1 ms apart: each copy is answered with the same ACK, byte for
    byte (one session, which then answers setpoints); a copy from another address is counted
    replayed and not answered."""
    with (
        running_server(lockstep=True, home=np.deg2rad(HOME_DEG)) as server,
        DocClient(server.address, KEY) as client,
        DocClient(server.address, KEY) as other,
    ):
        data = client.hello_bytes(0x5EED, 100.0)
        client.send(data)
        time.sleep(0.001)
        client.send(data)
        acks = []
        for _ in range(2):
            client.sock.settimeout(2.0)
            acks.append(client.sock.recv(4096))
        assert acks[0] == acks[1], "the same ACK, byte for byte"
        head, body = parse(KEY, acks[0])
        assert body["status"] == STATUS["OK"] and body["nonce"] == 0x5EED
        client.session = head["session"]
        other.send(data)
        other.sock.settimeout(0.3)
        with pytest.raises(TimeoutError):
            other.sock.recv(4096)
        b = client.reply(client.setpoint(body["q"])).body
        assert b["refusal"] == REFUSALS["NONE"]
        assert b["counters"][COUNTERS.index("replayed")] == 1, "the other address's copy"


def test_a_hello_retry_crossing_the_ack_keeps_one_session() -> None:
    """§4.1 through a 60 ms delay each way: the HELLO is retried (100 ms) before its ACK comes
    back (120 ms); the client's session is the robot's, and its setpoints are answered."""
    with (
        running_server(lockstep=True, home=np.deg2rad(HOME_DEG)) as server,
        FaultProxy(("127.0.0.1", 0), server.address, Faults(delay_s=0.06)).start() as proxy,
        DocClient(proxy.address, KEY) as client,
    ):
        ack = client.hello(100.0)
        assert ack["status"] == STATUS["OK"]
        for _ in range(5):
            assert client.reply(client.setpoint(ack["q"])).body["refusal"] == REFUSALS["NONE"]


def test_a_hello_while_the_arm_stops_is_refused_stopping() -> None:
    """§4.2: 20 ms after a refusal at 110 deg/s, the arm still stopping: a HELLO is answered
    STOPPING (session 0); retried with a fresh nonce, OK once the reference holds, with q at
    rest, and a setpoint at that q is taken."""
    with _robot(lockstep=False, watchdog_s=WATCHDOG_S, buffer_s=BUFFER_S) as (_, client, ack):
        setpoints = [_ramp(ack, k, speed_deg=110.0) for k in range(1, 42)]
        q, qd = setpoints[40]
        setpoints[40] = (_with_joint(q, 2, ack["q_max"][2] + math.radians(1.0)), qd)
        _stream(client, setpoints)
        refused = client.reply(41)
        assert refused.body["refusal"] == REFUSALS["RANGE"]
        client.until(refused.recv_ns / 1e9 + 0.02)
        busy = client.hello(100.0, wait_stopping=False)
        assert (busy["status"], busy["head"]["session"]) == (STATUS["STOPPING"], 0)
        ok = client.hello(100.0)
        assert ok["status"] == STATUS["OK"]
        zero = (0.0,) * JOINTS
        b = client.reply(client.setpoint(ok["q"], zero)).body
        assert b["refusal"] == REFUSALS["NONE"], "the ACK's q is where the reference rests"
        assert b["flags"] & flag("ACTIVE")


def test_the_acks_q_is_a_valid_setpoint_at_the_end_of_the_range() -> None:
    """§2: the elbow driven onto q_max at 100 deg/s and held (its encoder reads beyond q_max):
    the next session's ACK has q within [q_min, q_max], and a setpoint at it is taken."""
    with _robot(home_deg=(-10.0, -20.0, 120.0, 0.0), watchdog_s=2.0) as (_, client, ack):
        q, top, v = list(ack["q"]), ack["q_max"][2], math.radians(100.0)
        for _ in range(60):
            q[2] = min(top, q[2] + v * PERIOD_S)
            client.reply(
                client.setpoint(q, _with_joint((0.0,) * JOINTS, 2, v if q[2] < top else 0.0))
            )
        for _ in range(50):
            last = client.reply(client.setpoint(q))
        assert last.body["q"][2] > top + ack["q_atol"], "the encoder reads beyond q_max"
        client.reply(client.stop())
        again = client.hello(100.0)
        assert all(lo <= x <= hi for lo, x, hi in zip(again["q_min"], again["q"], again["q_max"],
                                                       strict=True))  # fmt: skip
        b = client.reply(client.setpoint(again["q"])).body
        assert (b["refusal"], b["applied_seq"]) == (REFUSALS["NONE"], 1)


# ------------------------------------------------------------------------ watchdog (§8)


def test_a_setpoint_due_in_the_trip_tick_does_not_rescue_it() -> None:
    """§8, lock-step: setpoints 1-20, then 26 (21-25 lost). 26 is due in the tick that begins
    (floor(W / P) + 1) P after 20's began: the watchdog trips there, and 26 is answered LATCHED."""
    with _robot() as (_, client, ack):
        for _ in range(20):
            client.reply(client.setpoint(ack["q"]))
        w = ack["watchdog_ns"] // PERIOD_NS
        assert w == 5
        r = client.reply(client.setpoint(ack["q"], seq=20 + w + 1))
        assert r.body["refusal"] == REFUSALS["LATCHED"] and r.has("WATCHDOG")
        trip = next(s for s in client.states if s.has("WATCHDOG"))
        assert trip.body["t_sim_ns"] - trip.body["t_applied_ns"] == (w + 2) * PERIOD_NS
        assert trip.body["applied_seq"] == 20


# --------------------------------------------------------------- what the document says (§17)


def test_a_hello_with_a_session_or_seq_is_malformed() -> None:
    """§2: a HELLO has session 0 and seq 0; any other is malformed, dropped without an answer."""
    with running_server(lockstep=True) as server, DocClient(server.address, KEY) as client:
        for kw in ({"session": 7}, {"seq": 3}):
            client.send(client.hello_bytes(secrets.randbits(64) or 1, 100.0, **kw))
            client.sock.settimeout(0.3)
            with pytest.raises(TimeoutError):
                client.sock.recv(4096)
        ack = client.hello(100.0)
        assert ack["status"] == STATUS["OK"]
        assert ack["counters"][COUNTERS.index("malformed")] == 2
    assert "session 0 and seq 0 in HELLO" in _doc()


def test_seq_zero_is_replayed_and_a_number_below_the_first_is_late() -> None:
    """§4.4, as documented: a setpoint numbered 0 counts replayed; once the first setpoint is
    taken, a number below it counts late. Neither is answered."""
    with _robot() as (_, client, ack):
        client.reply(client.setpoint(ack["q"], seq=10))
        client.send(client.setpoint_bytes(0, ack["q"], (0.0,) * JOINTS))
        client.send(client.setpoint_bytes(5, ack["q"], (0.0,) * JOINTS))
        b = client.reply(client.setpoint(ack["q"], seq=11)).body
        assert not client.replies(0) and not client.replies(5)
        assert b["counters"][COUNTERS.index("replayed")] == 1
        assert b["counters"][COUNTERS.index("late")] == 1
    text = re.sub(r"\s+", " ", _doc())
    assert (
        "numbered 0 counts `replayed`" in text and "below the session's first counts `late`" in text
    )


def test_setpoints_numbered_by_count_after_a_pause_are_late() -> None:
    """§5: setpoint s is due in tick i0 + (s - s0): a client that pauses 100 ms and numbers on by
    count is behind its ticks (late, unanswered); numbered by its clock, it is on time again."""
    with _robot(lockstep=False, watchdog_s=WATCHDOG_S, buffer_s=0.02) as (_, client, ack):
        zero, t0 = (0.0,) * JOINTS, time.monotonic()
        _stream(client, [(ack["q"], zero)] * 10, t0)
        client.until(t0 + 19 * PERIOD_S)  # a 100 ms pause: slots 11-19 pass unsent
        by_count = [client.setpoint(ack["q"], zero, seq=11 + i) for i in range(3)]
        by_clock = 1 + round((time.monotonic() - t0) / PERIOD_S) + 1  # one slot ahead
        _stream(client, [(ack["q"], zero)] * 5, time.monotonic(), first=by_clock)
        client.until(time.monotonic() + 0.3)
    assert all(not client.replies(k) for k in by_count)
    assert all(client.replies(k) for k in range(by_clock, by_clock + 5))
    assert "number their setpoints by the clock" in re.sub(r"\s+", " ", _doc())


def test_the_document_says_what_holding_and_the_states_mean() -> None:
    """§5: HOLDING says the reference is at rest, not the arm; a tick that applied a setpoint
    gets no state of its own in real time."""
    text = re.sub(r"\s+", " ", _doc())
    assert "HOLDING says the reference is at rest, not the arm" in text
    assert "a tick that applied a setpoint gets no state of its own" in text
    assert "until the arm is at rest" not in text and "states to rest" not in text
