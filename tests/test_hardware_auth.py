"""The authenticated rig link (protocol version 3, `hardware.auth`): key files, the handshake, and
what a forged, replayed or tampered packet can do to the emulated rig (nothing), in lock-step
on simulated time; the legitimate flight is the unauthenticated one to the last bit."""

from __future__ import annotations

import os
import secrets
import struct
from pathlib import Path

import numpy as np
import pytest

from smp_flightsim.control.registry import make_controller
from smp_flightsim.hardware.auth import (
    ClientHandshake,
    KeyFileError,
    Rejected,
    RigAuthenticator,
    create_key_file,
    encode_hello,
    key_id,
    read_key_file,
)
from smp_flightsim.hardware.config import HardwareConfig
from smp_flightsim.hardware.emulator import EmulatorParams, Faults
from smp_flightsim.hardware.link import run_on_rig
from smp_flightsim.hardware.lockstep import Lockstep, MemorySocket
from smp_flightsim.hardware.protocol import (
    Command,
    DriveStatus,
    Feedback,
    Mode,
    ProtocolError,
    SessionKeys,
    decode_command,
    decode_feedback,
    encode_command,
    encode_feedback,
)
from smp_flightsim.runlog import INDEX
from tests.test_hardware_lockstep import _pitch_loop

ADDR, ELSEWHERE = ("10.0.0.2", 40000), ("10.0.0.66", 40000)
KEY = bytes(range(32))
OTHER = bytes(range(1, 33))
PERIOD_NS = 20_000_000


# --- key files -----------------------------------------------------------------------------------


def test_a_key_file_is_made_owner_only_never_overwritten_and_refused_when_others_may_read_it(tmp_path):
    path = tmp_path / "rig.key"
    key = create_key_file(path)
    assert len(key) == 32 and os.stat(path).st_mode & 0o777 == 0o600 and read_key_file(path) == key
    assert key.hex() not in key_id(key) and len(key_id(key)) == 8
    with pytest.raises(KeyFileError, match="exists already"):
        create_key_file(path)
    for mode in (0o640, 0o604, 0o644, 0o660):
        os.chmod(path, mode)
        with pytest.raises(KeyFileError, match=f"readable or writable by others \\(mode {mode:04o}\\): chmod 600"):
            read_key_file(path)
    os.chmod(path, 0o400)
    assert read_key_file(path) == key  # owner read-only is fine
    bad = tmp_path / "bad.key"
    for text in ("", "smp-flightsim-rig-key-v1 abcd\n", f"other-header {key.hex()}\n", f"smp-flightsim-rig-key-v1 {'zz' * 32}\n"):
        bad.write_text(text)
        os.chmod(bad, 0o600)
        with pytest.raises(KeyFileError, match="not a key file"):
            read_key_file(bad)
    with pytest.raises(KeyFileError, match="not a regular file"):
        read_key_file(tmp_path)
    os.chmod(path, 0o600)
    (tmp_path / "link.key").symlink_to(path)
    with pytest.raises(KeyFileError, match="a symbolic link"):
        read_key_file(tmp_path / "link.key")
    with pytest.raises(KeyFileError, match="exists already"):
        create_key_file(tmp_path / "link.key")
    with pytest.raises(KeyFileError, match="cannot read key file"):
        read_key_file(tmp_path / "missing.key")


# --- packets ---------------------------------------------------------------------------------------


def _session(key: bytes = KEY) -> tuple[SessionKeys, RigAuthenticator]:
    rig, client = RigAuthenticator(key), ClientHandshake(key)
    welcome = rig.hello(client.hello, ADDR, busy=False)
    assert welcome is not None
    keys = client.answer(welcome)
    assert keys == rig.session and keys is not None
    return keys, rig


def _command(seq: int = 1, mode: Mode = Mode.ENABLE) -> Command:
    return Command(seq, 1000 * seq, mode, (1.0, -2.0, 3.0, 40.0, -50.0, 60.0), 3)


def _feedback() -> Feedback:
    return Feedback(3, 1, DriveStatus.ENABLED, 123, (1, 2, 3, 4, 5, 6), (1.0, 0.0, 0.0, 0.0), (0.5, 0.25, 0.125), 3)


def test_every_single_bit_flip_of_an_authenticated_packet_is_refused():
    keys, _ = _session()
    reasons: dict[str, int] = {}
    for packet, decode in ((encode_command(_command(), keys), lambda p: decode_command(p, (3,), keys)),
                           (encode_feedback(_feedback(), keys), lambda p: decode_feedback(p, (3,), keys))):  # fmt: skip
        assert decode(packet).sequence in (1, 3)
        for bit in range(8 * len(packet)):
            tampered = bytearray(packet)
            tampered[bit // 8] ^= 1 << (bit % 8)
            with pytest.raises(ProtocolError) as exc:
                decode(bytes(tampered))
            reasons[exc.value.reason] = reasons.get(exc.value.reason, 0) + 1
    assert sum(reasons.values()) == 8 * (68 + 124) and set(reasons) <= {"auth", "session", "magic", "version"} and reasons["auth"] > 1000


def test_a_packet_of_another_session_or_unauthenticated_is_refused():
    keys, _ = _session()
    other, _ = _session()
    packet = encode_command(_command(), keys)
    with pytest.raises(ProtocolError, match="another session") as exc:
        decode_command(packet, (3,), other)
    assert exc.value.reason == "session"
    forged = encode_command(_command(), SessionKeys(keys.session_id, secrets.token_bytes(32), secrets.token_bytes(32)))  # the id is on the wire
    with pytest.raises(ProtocolError, match="wrong authentication tag"):
        decode_command(forged, (3,), keys)
    v2 = encode_command(Command(1, 0, Mode.HOLD, (0.0,) * 6, 2))
    with pytest.raises(ProtocolError, match="unauthenticated") as exc:
        decode_command(v2, (3,), keys)
    assert exc.value.reason == "unauthenticated"
    with pytest.raises(ProtocolError) as exc:
        decode_command(packet, (3,), None)  # no session open
    assert exc.value.reason == "unauthenticated"


def test_the_handshake_refuses_a_wrong_key_a_replayed_hello_and_a_replayed_welcome():
    rig = RigAuthenticator(KEY)
    wrong = ClientHandshake(OTHER)
    with pytest.raises(Rejected):
        wrong.answer(rig.hello(wrong.hello, ADDR, busy=False))  # type: ignore[arg-type]
    assert rig.rejected == 1 and rig.session is None
    client = ClientHandshake(KEY)
    welcome = rig.hello(client.hello, ADDR, busy=False)
    assert rig.hello(client.hello, ADDR, busy=False) == welcome and rig.repeated == 1  # retransmitted: the same answer
    assert rig.hello(client.hello, ELSEWHERE, busy=False) is None and rig.replayed == 1  # from elsewhere: a replay
    assert rig.hello(ClientHandshake(KEY).hello, ELSEWHERE, busy=True) is None and rig.busy == 1
    rig.close()
    assert rig.hello(client.hello, ADDR, busy=False) is None and rig.replayed == 2  # after the session: a replay
    later = ClientHandshake(KEY)
    with pytest.raises(ProtocolError) as exc:
        later.answer(welcome)  # type: ignore[arg-type]  # an old WELCOME to a new HELLO
    assert exc.value.reason == "replay"
    with pytest.raises(ProtocolError) as exc:
        ClientHandshake(OTHER).answer(welcome)  # type: ignore[arg-type]
    assert exc.value.reason == "auth"
    hello = encode_hello(KEY, secrets.token_bytes(16))
    with pytest.raises(ProtocolError):
        rig.hello(hello[:-1], ADDR, busy=False)
    assert rig.malformed == 1


# --- the emulated rig ----------------------------------------------------------------------------------


def _untouched(rig: Lockstep) -> np.ndarray:
    """The joints of a twin of the rig (same parameters) left alone for as long: where the rig is
    when nobody commands it (disabled drives hold with a finite stiffness, so it sags by microradians)."""
    twin = Lockstep(rig.emulator.params)
    try:
        twin.emulator.run_until(rig.emulator.time_ns)
        return twin.emulator.plant.buffers.q.copy()
    finally:
        twin.close()


def _serve(rig: Lockstep, sock: MemorySocket, datagrams: list[bytes], periods: int = 1) -> list[bytes]:
    """Send the datagrams to the rig, one per period, then let `periods` more pass; what came back."""
    got = []
    for d in datagrams:
        sock.sendto(d, rig.address)
        rig.emulator.run_until(rig.emulator.time_ns + PERIOD_NS)
    rig.emulator.run_until(rig.emulator.time_ns + periods * PERIOD_NS)
    while True:
        try:
            got.append(sock.recvfrom(2048)[0])
        except BlockingIOError:
            return got


def _moving_commands(version: int, keys: SessionKeys | None = None, start: int = 1) -> list[bytes]:
    """HOLD (enable), then ENABLE with set-points: what would move the rig."""
    out = [encode_command(Command(start + k, 0, Mode.HOLD, (0.0,) * 6, version), keys) for k in range(5)]
    return out + [encode_command(Command(start + 5 + k, 0, Mode.ENABLE, (20.0, 20.0, 20.0, 30.0, 30.0, 30.0), version), keys) for k in range(50)]


def test_a_sender_without_the_key_cannot_enable_or_move_the_rig():
    rig = Lockstep(EmulatorParams(key=KEY))
    try:
        attacker = rig.connect(("memory", 66))
        # no key at all: the unauthenticated protocol, STOP included
        back = _serve(rig, attacker, _moving_commands(2) + [encode_command(Command(99, 0, Mode.STOP, (0.0,) * 6, 2))])
        # a wrong key: its HELLO is rejected, and commands of a made-up session go nowhere
        wrong = ClientHandshake(OTHER)
        back += _serve(rig, attacker, [wrong.hello])
        made_up = SessionKeys(secrets.randbits(64), secrets.token_bytes(32), secrets.token_bytes(32))
        back += _serve(rig, attacker, _moving_commands(3, made_up), periods=10)
        stats = rig.emulator.stats()
        with pytest.raises(Rejected):
            wrong.answer(back[0])
        assert len(back) == 1  # the REJECT, and no feedback: the attacker never became the rig's peer
        assert stats["drive_enables"] == 0 and stats["commands_accepted"] == 0 and not rig.emulator.enabled
        assert stats["commands_dropped_unauthenticated"] == 56 + 55 and stats["hellos_rejected"] == 1
        np.testing.assert_array_equal(rig.emulator.plant.buffers.q, _untouched(rig))  # not a bit of motion
    finally:
        rig.close()


def test_during_a_flight_forged_packets_and_an_unauthenticated_stop_take_nothing(tmp_path):
    """A forger that sees the session id on the wire (and spoofs the client's address) sends
    commands with made-up tags and an unauthenticated STOP while the rig is flying: all counted and
    dropped; the rig stays enabled and the flight completes."""
    rig = Lockstep(EmulatorParams(key=KEY))
    ref = _pitch_loop()
    try:
        client = rig.transport
        forged_at = {100, 200, 300}

        def on_row(row: np.ndarray) -> None:
            k = int(round(row[0] / 0.02))
            if k in forged_at and rig.emulator.auth is not None and rig.emulator.auth.session is not None:
                sid = rig.emulator.auth.session.session_id
                fake = SessionKeys(sid, secrets.token_bytes(32), secrets.token_bytes(32))
                for c in _moving_commands(3, fake, start=10**6):
                    client.sendto(c, rig.address)
                client.sendto(encode_command(Command(10**7, 0, Mode.STOP, (0.0,) * 6, 2)), rig.address)

        run = run_on_rig(make_controller("dob-smc"), ref, rig.config(HardwareConfig(rig.address, key=KEY)), on_row, clock=rig.clock,
                           transport=client)  # fmt: skip
        stats = rig.emulator.stats()
    finally:
        rig.close()
    assert run.stop.reason is None and run.protocol == 3 and len(run.table) == len(ref.pose)
    assert stats["commands_dropped_auth"] == 3 * 55 and stats["commands_dropped_unauthenticated"] == 3 and stats["drive_enables"] == 1
    assert np.max(run.table[:, INDEX["att_err_deg"]]) < 1.0


class _Tap:
    """A transport that keeps a copy of every datagram sent through it (a captured link)."""

    def __init__(self, inner: MemorySocket) -> None:
        self.inner, self.sent = inner, []

    def sendto(self, data: bytes, address: tuple[str, int], /) -> int:
        self.sent.append(bytes(data))
        return self.inner.sendto(data, address)

    def __getattr__(self, name: str):  # recvfrom, getsockname, setblocking, close
        return getattr(self.inner, name)


def test_a_captured_flight_replayed_later_is_refused():
    rig = Lockstep(EmulatorParams(key=KEY))
    try:
        tap = _Tap(rig.transport)
        short = _pitch_loop()
        run = run_on_rig(make_controller("dob-smc"), short, rig.config(HardwareConfig(rig.address, key=KEY)), clock=rig.clock, transport=tap)
        assert run.stop.reason is None
        rig.emulator.run_until(rig.emulator.time_ns + 2_000_000_000)  # silent for 2 s: the session is over
        assert rig.emulator.auth is not None and rig.emulator.auth.session is None
        before = rig.emulator.stats()
        q_before, t_before = rig.emulator.plant.buffers.q.copy(), rig.emulator.time_ns
        replayer = rig.connect(("memory", 1))  # even from the client's own address
        back = _serve(rig, replayer, tap.sent, periods=10)
        after = rig.emulator.stats()
        moved = np.max(np.abs(rig.emulator.plant.buffers.q - q_before))
    finally:
        rig.close()
    assert rig.emulator.time_ns > t_before and moved < 1e-4  # disabled: at most the sag of held drives (rad, m)
    hellos = sum(1 for d in tap.sent if d[:4] == b"SMPH")
    assert hellos == 1 and back == []
    assert after["hellos_replayed"] == before["hellos_replayed"] + 1 and after["hellos_welcomed"] == 1
    assert after["commands_accepted"] == before["commands_accepted"] and after["drive_enables"] == 1
    assert after["commands_dropped_unauthenticated"] - before.get("commands_dropped_unauthenticated", 0) == len(tap.sent) - hellos


def test_a_command_replayed_within_its_session_is_refused():
    rig = Lockstep(EmulatorParams(key=KEY))
    try:
        sock = rig.connect(("memory", 1))
        client = ClientHandshake(KEY)
        (welcome,) = _serve(rig, sock, [client.hello])
        keys = client.answer(welcome)
        hold = [encode_command(Command(k, 0, Mode.HOLD, (0.0,) * 6, 3), keys) for k in (1, 2)]
        _serve(rig, sock, [*hold, hold[0], hold[1]])
        stats = rig.emulator.stats()
    finally:
        rig.close()
    assert stats["commands_accepted"] == 2 and stats["commands_dropped_sequence"] == 2 and stats["drive_enables"] == 1


def test_the_keyed_flight_tracks_as_the_unauthenticated_one_and_bit_flips_are_caught():
    """The MAC changes what travels, not what flies: a keyed lock-step loop through the vertical
    meets the lock-step figure (attitude e_Max < 1 deg) and tracks as the unkeyed one (e_Max within
    2 %: the handshake's round trip starts it a period or two later on the rig's clock, so the
    logs are not bit-equal). With 2 % of the datagrams bit-flipped each way, the tags catch every
    one (counted as auth, none as checksum) and the flight still completes."""
    ref = _pitch_loop()
    tables = []
    for key in (None, KEY):
        rig = Lockstep(EmulatorParams(key=key))
        try:
            run = rig.run_on_rig(make_controller("dob-smc"), ref, HardwareConfig(rig.address, key=key))
        finally:
            rig.close()
        assert run.stop.reason is None and run.protocol == (3 if key else 2)
        tables.append(run.table)
    emax = [float(np.max(t[:, INDEX["att_err_deg"]])) for t in tables]
    assert emax[1] < 1.0 and emax[1] == pytest.approx(emax[0], rel=0.02), emax
    assert len(tables[0]) == len(tables[1]) == len(ref.pose)
    rig = Lockstep(EmulatorParams(key=KEY, faults=Faults(corrupt=0.02), seed=3))
    try:
        run = rig.run_on_rig(make_controller("dob-smc"), ref, HardwareConfig(rig.address, key=KEY))
        stats = rig.emulator.stats()
    finally:
        rig.close()
    corrupted = stats["injected_corruptions"]
    refused = run.link["feedback_dropped"] + stats["commands_received"] - stats["commands_accepted"] + stats["hellos_malformed"] + stats["hellos_rejected"]
    assert corrupted > 50 and refused == corrupted and run.link["auth"] > 0.6 * run.link["feedback_dropped"]  # most bits are under the tag
    assert "checksum" not in run.link and "commands_dropped_checksum" not in stats
    assert run.stop.reason is None and np.max(run.table[:, INDEX["att_err_deg"]]) < 1.0


def test_the_hello_layout_is_the_documented_one():
    nonce = bytes(range(16))
    hello = encode_hello(KEY, nonce)
    assert len(hello) == 40 and hello[:4] == b"SMPH" and struct.unpack(">H", hello[4:6])[0] == 3 and hello[8:24] == nonce
    assert len(encode_command(_command(), _session()[0])) == 68 and len(encode_feedback(_feedback(), _session()[0])) == 124


def test_the_key_file_command_and_a_key_on_no_command_line(tmp_path, capsys):
    import launch

    path = tmp_path / "k"
    assert launch.main(["key-file", str(path)]) == 0
    out = capsys.readouterr().out
    key = read_key_file(Path(path))
    assert key.hex() not in out and key_id(key) in out and os.stat(path).st_mode & 0o777 == 0o600
    assert launch.main(["key-file", str(path)]) == 2 and "never overwritten" in capsys.readouterr().err


def test_a_slow_link_still_authenticates_and_a_wrong_key_over_it_is_still_refused():
    """130 ms each way: the round trip (0.26 s) is longer than the HELLO's repeat (0.25 s)."""
    ref = _pitch_loop()
    for key, rig_key in ((KEY, KEY), (OTHER, KEY)):
        rig = Lockstep(EmulatorParams(key=rig_key, faults=Faults(delay_ms=130.0)))
        try:
            run = rig.run_on_rig(make_controller("dob-smc"), ref, HardwareConfig(rig.address, key=key))
            stats = rig.emulator.stats()
        finally:
            rig.close()
        if key == rig_key:
            assert run.stop.reason is None and len(run.table) == len(ref.pose) and stats["hellos_welcomed"] == 1
        else:
            assert run.authentication_failed and "refused key" in str(run.stop.reason) and stats["drive_enables"] == 0


def test_the_session_s_commands_count_only_from_the_address_that_opened_it():
    """A copy of the client's first command, sent from elsewhere ahead of it, does not make the
    copier the rig's peer: it is a stranger's; the client flies."""
    rig = Lockstep(EmulatorParams(key=KEY))
    try:
        copier = MemorySocket(("memory", 66))
        rig_end = rig.emulator.endpoint.sock
        tap = _Tap(rig.transport)
        copied: list[bool] = []

        def copy_first_command(data: bytes, address: tuple[str, int], /) -> int:
            if data[:4] == b"SMPC" and not copied:
                copied.append(True)
                rig_end._queue.append((bytes(data), copier.getsockname()))  # type: ignore[union-attr]  # ahead of the original
            return rig.transport.sendto(data, address)

        tap.sendto = copy_first_command  # type: ignore[method-assign]
        run = run_on_rig(make_controller("dob-smc"), _pitch_loop(), rig.config(HardwareConfig(rig.address, key=KEY)), clock=rig.clock,
                           transport=tap)  # fmt: skip
        stats = rig.emulator.stats()
    finally:
        rig.close()
    assert copied and run.stop.reason is None and stats["commands_dropped_stranger"] == 1 and stats["drive_enables"] == 1
