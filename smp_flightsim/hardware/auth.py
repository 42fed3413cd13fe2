"""Who may move the rig: its secret key, the handshake that opens a session, and the session keys
that authenticate every packet of protocol version 3 (`docs/hardware-protocol.md`).

The rig (its real-time target; here the emulator) holds a 32-byte secret key, and so does the
outer loop allowed to fly it. A session opens with a handshake:
1. HELLO, outer loop -> rig: a fresh 16-byte nonce N_c, tagged with the key: whoever sends it
   holds the key (a HELLO with a wrong tag gets a REJECT, which says only that);
2. WELCOME, rig -> outer loop: N_c echoed, the rig's fresh nonce N_r and a session id, tagged with
   the key: the rig holds the key, and the answer is to this HELLO.
Both ends then derive one key per direction, K_cmd = HMAC(K, "smp-flightsim v3 command" N_c N_r)
and K_fb likewise, so a session's packets belong to it alone (a packet of another session, or
replayed from one, fails its tag; within one session sequence numbers only advance). A HELLO
whose nonce the rig has seen before is a replay and is dropped. Tags are HMAC-SHA-256 truncated
to 16 bytes (128 bits), compared in constant time (`hmac.compare_digest`); everything is the
standard library's `hmac`, `hashlib` and `secrets`.

Key files: one line `smp-flightsim-rig-key-v1 <64 hex digits>`, created with owner-only
permissions (0600, `create_key_file`); a key file that group or others may read or write is
refused (`read_key_file`). The key never appears on a command line or in a log; logs name it by
its id, a hash of it (`key_id`).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import struct
import zlib
from collections import deque
from pathlib import Path

from smp_flightsim.hardware.protocol import TAG_BYTES, VERSION_AUTH, ProtocolError, SessionKeys
from smp_flightsim.hardware.protocol import mac as tag

KEY_BYTES = 32
NONCE_BYTES = 16
KEY_HEADER = "smp-flightsim-rig-key-v1"
HELLO_MAGIC = 0x534D5048  # "SMPH"
WELCOME_MAGIC = 0x534D5057  # "SMPW"
REJECT_MAGIC = 0x534D5052  # "SMPR"
_HELLO = struct.Struct(">IH2x16s")
_WELCOME = struct.Struct(">IH2x16s16sQ")
_REJECT = struct.Struct(">IHH16s")
HELLO_SIZE = _HELLO.size + TAG_BYTES  # 40
WELCOME_SIZE = _WELCOME.size + TAG_BYTES  # 64
REJECT_SIZE = _REJECT.size + 4  # 28, with a CRC-32
REJECT_BAD_TAG = 1  # the only reason: the HELLO's tag does not match the rig's key


class KeyFileError(ValueError):
    """A key file that cannot be used; the message is one line naming the file."""


def key_id(key: bytes) -> str:
    """A name for the key that can be logged: 8 hex digits of a hash of it (reveals nothing of it)."""
    return hashlib.sha256(b"smp-flightsim key id" + key).hexdigest()[:8]


def create_key_file(path: Path) -> bytes:
    """Write a new random key to `path`, readable and writable by its owner only (0600); never
    over an existing file. KeyFileError when it exists or cannot be written."""
    key = secrets.token_bytes(KEY_BYTES)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise KeyFileError(f"key file {path} exists already: it is never overwritten (remove it first to replace the rig's key)") from None
    except OSError as exc:
        raise KeyFileError(f"cannot create key file {path}: {exc.strerror}") from None
    with os.fdopen(fd, "w") as f:
        os.fchmod(fd, 0o600)
        f.write(f"{KEY_HEADER} {key.hex()}\n")
    return key


def read_key_file(path: Path) -> bytes:
    """The key in `path`. KeyFileError when it is missing, not a regular file, readable or
    writable by group or others, or not a key file."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise KeyFileError(f"cannot read key file {path}: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise KeyFileError(f"key file {path} is not a regular file")
    if st.st_mode & 0o077:
        raise KeyFileError(f"key file {path} is readable or writable by others (mode {stat.S_IMODE(st.st_mode):04o}): chmod 600 {path}")
    try:
        words = path.read_text(encoding="ascii").split()
    except (OSError, UnicodeDecodeError) as exc:
        raise KeyFileError(f"cannot read key file {path}: {exc}") from None
    if len(words) != 2 or words[0] != KEY_HEADER or len(words[1]) != 2 * KEY_BYTES:
        raise KeyFileError(f"{path} is not a key file (expected one line '{KEY_HEADER} <64 hex digits>'; launch.py key-file makes one)")
    try:
        return bytes.fromhex(words[1])
    except ValueError:
        raise KeyFileError(f"{path} is not a key file (its key is not hex digits)") from None


def session_keys(key: bytes, client_nonce: bytes, rig_nonce: bytes, session_id: int) -> SessionKeys:
    derive = lambda label: hmac.new(key, label + client_nonce + rig_nonce, hashlib.sha256).digest()  # noqa: E731
    return SessionKeys(session_id, derive(b"smp-flightsim v3 command"), derive(b"smp-flightsim v3 feedback"))


def encode_hello(key: bytes, client_nonce: bytes) -> bytes:
    body = _HELLO.pack(HELLO_MAGIC, VERSION_AUTH, client_nonce)
    return body + tag(key, body)


def encode_welcome(key: bytes, client_nonce: bytes, rig_nonce: bytes, session_id: int) -> bytes:
    body = _WELCOME.pack(WELCOME_MAGIC, VERSION_AUTH, client_nonce, rig_nonce, session_id)
    return body + tag(key, body)


def encode_reject(client_nonce: bytes, reason: int = REJECT_BAD_TAG) -> bytes:
    body = _REJECT.pack(REJECT_MAGIC, VERSION_AUTH, reason, client_nonce)
    return body + struct.pack(">I", zlib.crc32(body))


def magic_of(packet: bytes) -> int | None:
    return struct.unpack(">I", packet[:4])[0] if len(packet) >= 4 else None


def _checked(packet: bytes, size: int, layout: struct.Struct, magic: int, what: str) -> tuple[object, ...]:
    if len(packet) != size:
        raise ProtocolError(f"{what}: {len(packet)} bytes, expected {size}", "size")
    fields = layout.unpack(packet[: layout.size])
    if fields[0] != magic:
        raise ProtocolError(f"{what}: bad magic", "magic")
    if fields[1] != VERSION_AUTH:
        raise ProtocolError(f"{what}: version {fields[1]}, expected {VERSION_AUTH}", "version")
    return fields


class RigAuthenticator:
    """The rig's side: answers HELLOs, holds the session, counts what it refused. One session at a
    time: a HELLO is taken when none is open (`open`), and the session ends with `close` (the rig
    released its peer)."""

    def __init__(self, key: bytes, seen_nonces: int = 4096) -> None:
        self._key = key
        self.session: SessionKeys | None = None
        self._seen: deque[bytes] = deque(maxlen=seen_nonces)
        self.hellos = 0  # valid HELLOs that opened a session
        self.rejected = 0  # HELLOs with a wrong tag (answered with REJECT)
        self.replayed = 0  # HELLOs with a nonce seen before
        self.busy = 0  # valid HELLOs while a session was open
        self.malformed = 0  # datagrams with HELLO's magic that are no HELLO (counted by the caller)

    def hello(self, packet: bytes, session_open: bool) -> bytes | None:
        """The answer to a HELLO datagram (WELCOME or REJECT), or None when it is dropped (counted:
        malformed, replayed, or a session is open). ProtocolError for a malformed one."""
        _, _, nonce = _checked(packet, HELLO_SIZE, _HELLO, HELLO_MAGIC, "hello")
        assert isinstance(nonce, bytes)
        if not hmac.compare_digest(tag(self._key, packet[: _HELLO.size]), packet[_HELLO.size :]):
            self.rejected += 1
            return encode_reject(nonce)
        if nonce in self._seen:
            self.replayed += 1
            return None
        self._seen.append(nonce)
        if session_open:
            self.busy += 1
            return None
        rig_nonce, sid = secrets.token_bytes(NONCE_BYTES), secrets.randbits(64)
        self.session = session_keys(self._key, nonce, rig_nonce, sid)
        self.hellos += 1
        return encode_welcome(self._key, nonce, rig_nonce, sid)

    def close(self) -> None:
        self.session = None


class ClientHandshake:
    """The outer loop's side of one handshake: the HELLO to send, and the session from the answer."""

    def __init__(self, key: bytes) -> None:
        self._key = key
        self.nonce = secrets.token_bytes(NONCE_BYTES)
        self.hello = encode_hello(key, self.nonce)

    def answer(self, packet: bytes) -> SessionKeys | None:
        """The session from a WELCOME to this HELLO; None for anything else (ProtocolError, reason
        `auth`, for a WELCOME with a wrong tag). `Rejected` for the rig's REJECT of this HELLO."""
        m = magic_of(packet)
        if m == REJECT_MAGIC:
            if len(packet) == REJECT_SIZE and struct.unpack(">I", packet[-4:])[0] == zlib.crc32(packet[:-4]):
                _, _, _, nonce = _REJECT.unpack(packet[:-4])
                if nonce == self.nonce:
                    raise Rejected()
            raise ProtocolError("reject: not for this hello", "value")
        _, _, nonce, rig_nonce, sid = _checked(packet, WELCOME_SIZE, _WELCOME, WELCOME_MAGIC, "welcome")
        if not hmac.compare_digest(tag(self._key, packet[: _WELCOME.size]), packet[_WELCOME.size :]):
            raise ProtocolError("welcome: wrong tag (the rig's key is another)", "auth")
        if nonce != self.nonce:
            raise ProtocolError("welcome: to another hello (replayed)", "replay")
        assert isinstance(rig_nonce, bytes) and isinstance(sid, int)
        return session_keys(self._key, self.nonce, rig_nonce, sid)


class Rejected(Exception):
    """The rig answered the HELLO with REJECT: it holds another key."""
