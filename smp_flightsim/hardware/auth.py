"""Who may move the rig: its secret key, the handshake that opens a session, and the session keys
that authenticate every packet of protocol version 3 (`docs/hardware-protocol.md`).

The rig (its real-time target; here the emulator) holds a 32-byte secret key, and so does the
outer loop allowed to fly it. A session opens with a handshake:
1. HELLO, outer loop -> rig: a fresh 16-byte nonce N_c, tagged with the key: whoever sends it
   holds the key (a HELLO with a wrong tag gets a REJECT, which says only that);
2. WELCOME, rig -> outer loop: N_c echoed, the rig's fresh nonce N_r and a session id, tagged with
   the key: the rig holds the key, and the answer is to this HELLO (sent again for the same HELLO
   repeated, so a slow link completes).
Both ends then derive one key per direction, K_cmd = HMAC(K, "smp-flightsim v3 command" N_c N_r)
and K_fb likewise, so a session's packets belong to it alone (a packet of another session, or
replayed from one, fails its tag; within one session sequence numbers only advance). A HELLO
whose nonce the rig has seen before is a replay and is dropped (but its own session's, from its
address). Limits (docs/hardware-protocol.md): no encryption; the memory of seen nonces does not
survive a restart of the rig. Tags are HMAC-SHA-256 truncated
to 16 bytes (128 bits), compared in constant time (`hmac.compare_digest`); everything is the
standard library's `hmac`, `hashlib` and `secrets`.

Key files: one line `smp-flightsim-rig-key-v1 <64 hex digits>`, created with owner-only
permissions (0600, `create_key_file`); a key file that group or others may read or write is
refused (`read_key_file`). The key never appears on a command line or in a log; logs name it by
its id, a hash of it (`key_id`).
"""

from __future__ import annotations

import errno
import hashlib
import hmac
import os
import secrets
import stat
import struct
from collections import deque
from pathlib import Path

from smp_flightsim.hardware.protocol import (
    TAG_BYTES,
    VERSION_AUTH,
    ProtocolError,
    SessionKeys,
    check_head,
    crc_intact,
    seal,
    tag_intact,
)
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
    over an existing file (nor through a symbolic link). KeyFileError when it exists or cannot be
    written (nothing is left behind)."""
    key = secrets.token_bytes(KEY_BYTES)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    except FileExistsError:
        raise KeyFileError(f"key file {path} exists already: it is never overwritten (remove it first to replace the rig's key)") from None
    except OSError as exc:
        raise KeyFileError(f"cannot create key file {path}: {exc.strerror}") from None
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, f"{KEY_HEADER} {key.hex()}\n".encode("ascii"))
    except OSError as exc:
        os.close(fd)
        path.unlink(missing_ok=True)
        raise KeyFileError(f"cannot write key file {path}: {exc.strerror}") from None
    os.close(fd)
    return key


def read_key_file(path: Path) -> bytes:
    """The key in `path`, checked and read through one descriptor (no symbolic link followed at
    the last step). KeyFileError when it is missing, not a regular file, not this user's, readable
    or writable by group or others, or not a key file."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        why = "a symbolic link (give the file itself)" if exc.errno == errno.ELOOP else exc.strerror
        raise KeyFileError(f"cannot read key file {path}: {why}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise KeyFileError(f"key file {path} is not a regular file")
        if st.st_uid != os.geteuid():
            raise KeyFileError(f"key file {path} belongs to another user (uid {st.st_uid}): use your own copy, mode 0600")
        if st.st_mode & 0o077:
            raise KeyFileError(f"key file {path} is readable or writable by others (mode {stat.S_IMODE(st.st_mode):04o}): chmod 600 {path}")
        data = os.read(fd, 4096)
    finally:
        os.close(fd)
    try:
        words = data.decode("ascii").split()
    except UnicodeDecodeError:
        words = []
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
    return seal(body)


def magic_of(packet: bytes) -> int | None:
    return struct.unpack(">I", packet[:4])[0] if len(packet) >= 4 else None


class RigAuthenticator:
    """The rig's side: answers HELLOs, holds the session and where its HELLO came from (`address`),
    counts what it refused. One session at a time; the rig says when it is `busy` (a session that
    has been commanded, or one pending for another address) and ends it with `close`."""

    def __init__(self, key: bytes, seen_nonces: int = 4096) -> None:
        self._key = key
        self.session: SessionKeys | None = None
        self.address: tuple[str, int] | None = None
        self._nonce = b""
        self._welcome = b""
        self._seen: deque[bytes] = deque(maxlen=seen_nonces)
        self.hellos = 0  # HELLOs that opened a session
        self.repeated = 0  # the open session's HELLO again from its address: its WELCOME again
        self.rejected = 0  # HELLOs with a wrong tag (answered with REJECT)
        self.replayed = 0  # HELLOs with a nonce seen before
        self.busy = 0  # valid HELLOs while the rig was busy
        self.malformed = 0  # datagrams with HELLO's magic that are no HELLO

    def hello(self, packet: bytes, address: tuple[str, int], busy: bool) -> bytes | None:
        """The answer to a HELLO datagram from `address`: REJECT for a wrong tag; the open
        session's WELCOME again for its own HELLO retransmitted from its address (so a slow link
        still completes); a new session's WELCOME unless the nonce was seen before (a replay) or
        the rig is `busy`; None (counted) otherwise. ProtocolError for a malformed one (counted)."""
        try:
            (nonce,) = check_head(packet, HELLO_SIZE, _HELLO, HELLO_MAGIC, "hello")[2:]
        except ProtocolError:
            self.malformed += 1
            raise
        assert isinstance(nonce, bytes)
        if not tag_intact(self._key, packet):
            self.rejected += 1
            return encode_reject(nonce)
        if self.session is not None and nonce == self._nonce and address == self.address:
            self.repeated += 1
            return self._welcome
        if nonce in self._seen:
            self.replayed += 1
            return None
        if busy:
            self.busy += 1  # not remembered: the same HELLO is answered once the rig is free
            return None
        self._seen.append(nonce)
        rig_nonce, sid = secrets.token_bytes(NONCE_BYTES), secrets.randbits(64)
        self.session = session_keys(self._key, nonce, rig_nonce, sid)
        self.address, self._nonce = address, nonce
        self._welcome = encode_welcome(self._key, nonce, rig_nonce, sid)
        self.hellos += 1
        return self._welcome

    def close(self) -> None:
        self.session, self.address = None, None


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
            if len(packet) == REJECT_SIZE and crc_intact(packet):
                _, _, _, nonce = _REJECT.unpack(packet[:-4])
                if nonce == self.nonce:
                    raise Rejected()
            raise ProtocolError("reject: not for this hello", "value")
        nonce, rig_nonce, sid = check_head(packet, WELCOME_SIZE, _WELCOME, WELCOME_MAGIC, "welcome")[2:]
        if not tag_intact(self._key, packet):
            raise ProtocolError("welcome: wrong tag (the rig's key is another)", "auth")
        if nonce != self.nonce:
            raise ProtocolError("welcome: to another hello (replayed)", "replay")
        assert isinstance(rig_nonce, bytes) and isinstance(sid, int)
        return session_keys(self._key, self.nonce, rig_nonce, sid)


class Rejected(Exception):
    """The rig answered the HELLO with REJECT: it holds another key."""
