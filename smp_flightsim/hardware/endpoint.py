"""One end of the UDP link: a non-blocking socket that keeps only valid packets from its peer.

Both sides use it: the outer loop (peer = the configured rig) and the emulator (peer = the first
host that sends it a valid command). Every datagram is counted once, as accepted or under the
reason it was dropped: a `protocol.ProtocolError` reason (size, checksum, magic, version,
value), `stranger` (another address than the peer) or `sequence` (a sequence number that does
not advance: a duplicate, or one overtaken by a later packet). `lost` counts the sequence
numbers skipped between accepted packets.

The socket is a UDP socket by default; anything with the few methods of `Transport` can stand in
for it (the lock-step mode's in-memory datagrams, `hardware.lockstep`).
"""

from __future__ import annotations

import socket
from collections import Counter
from collections.abc import Callable
from typing import Generic, Protocol, TypeVar

from smp_flightsim.hardware.protocol import ProtocolError

Address = tuple[str, int]
_HALF = 1 << 31


class Transport(Protocol):
    """The part of a datagram socket an `Endpoint` uses."""

    def sendto(self, data: bytes, address: Address, /) -> int: ...

    def recvfrom(self, bufsize: int, /) -> tuple[bytes, Address]: ...

    def getsockname(self) -> Address: ...

    def setblocking(self, flag: bool, /) -> None: ...

    def close(self) -> None: ...


class _Sequenced(Protocol):
    @property
    def sequence(self) -> int: ...


P = TypeVar("P", bound=_Sequenced)


def resolve(host: str, port: int, any_port: bool = False) -> Address:
    """(IPv4 address, port) of host:port; ValueError with the reason when it does not resolve.
    Port 0 (any free one, for an address to listen on) only with any_port."""
    if not (0 if any_port else 1) <= port < 65536:
        raise ValueError(f"port must be {0 if any_port else 1}..65535, got {port}")
    try:
        return socket.gethostbyname(host), port
    except OSError as exc:
        raise ValueError(f"cannot resolve {host!r}: {exc}") from None


def parse_address(text: str, any_port: bool = False) -> Address:
    """HOST:PORT -> (IPv4 address, port); ValueError naming what is wrong (`resolve`)."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"expected HOST:PORT, got {text!r}")
    return resolve(host, int(port), any_port)


class Endpoint(Generic[P]):
    """A bound non-blocking UDP socket (or the given `transport`, already bound; `bind` is then
    unused) with a decoder, a peer filter and drop counters."""

    def __init__(
        self, bind: Address, decode: Callable[[bytes], P], peer: Address | None = None, transport: Transport | None = None
    ) -> None:
        self._decode = decode
        self.peer = peer
        if transport is None:
            udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                udp.bind(bind)
            except OSError as exc:
                udp.close()
                raise OSError(exc.errno, f"cannot bind UDP {bind[0]}:{bind[1]}: {exc.strerror}") from None
            transport = udp
        self.sock: Transport = transport
        self.sock.setblocking(False)
        self.counts: Counter[str] = Counter()
        self._last_seq: int | None = None

    @property
    def address(self) -> Address:
        host, port = self.sock.getsockname()[:2]
        return host, port

    def receive_raw(self) -> list[tuple[bytes, Address]]:
        """Every datagram waiting, unchecked."""
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
                continue
            out.append((data, (addr[0], addr[1])))

    def accept(self, data: bytes, addr: Address) -> P | None:
        """The packet if valid and from the peer (the first valid sender becomes the peer when none
        was configured); None, counted, otherwise."""
        self.counts["received"] += 1
        if self.peer is not None and addr != self.peer:
            self.counts["stranger"] += 1
            return None
        try:
            packet = self._decode(data)
        except ProtocolError as exc:
            self.counts[exc.reason] += 1
            return None
        if self._last_seq is not None:
            ahead = (packet.sequence - self._last_seq) & 0xFFFFFFFF
            if ahead == 0 or ahead >= _HALF:
                self.counts["sequence"] += 1
                return None
            self.counts["lost"] += ahead - 1
        self.peer = self.peer or addr
        self._last_seq = packet.sequence
        self.counts["accepted"] += 1
        return packet

    def expect(self, peer: Address) -> None:
        """Take packets from `peer` only, its sequence anew (the rig, once a session's handshake
        named the peer)."""
        self.peer = peer
        self._last_seq = None

    def release_peer(self) -> None:
        """Forget a learned peer: the next valid sender becomes the peer (its sequence starts anew)."""
        self.peer = None
        self._last_seq = None

    def poll(self) -> list[P]:
        """Every valid packet waiting, oldest first."""
        return [p for d, a in self.receive_raw() if (p := self.accept(d, a)) is not None]

    def send(self, data: bytes, to: Address | None = None) -> None:
        """Send to `to` or the peer; a refused or failed send is counted, never raised (UDP)."""
        dest = to or self.peer
        if dest is None:
            return
        try:
            self.sock.sendto(data, dest)
            self.counts["sent"] += 1
        except OSError:
            self.counts["send_failed"] += 1

    def dropped(self) -> int:
        """Datagrams received and dropped (any reason)."""
        return self.counts["received"] - self.counts["accepted"]

    def close(self) -> None:
        self.sock.close()
