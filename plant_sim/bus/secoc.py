"""The aggregated MAC of the bus (SecOC-style; docs/firmware-core.md "SecOC", dbc/suspension.dbc
PLANT_Auth / ECU_Auth): every 20 ms a sender sends one 6-byte frame, a 32-bit HalfSipHash-2-4 tag
over every frame it sent in the window (ID low byte, ID high byte, the payload, in order) and then
the 16-bit freshness value (low byte first). The C side is firmware/core/mac.c and auth.c; both are
checked against the reference's published vectors (tests/vectors/mac/halfsiphash24_32.csv).

HalfSipHash-2-4 (Aumasson, Bernstein; reference github.com/veorq/SipHash halfsiphash.c, outlen
4): a 64-bit key, 32-bit ARX words, 2 compression and 4 finalisation rounds. The tag is the
reference's 4 output bytes read little-endian, so a little-endian 32-bit signal carries them in
order.
"""
from __future__ import annotations

import enum
import struct
from collections.abc import Mapping
from pathlib import Path

KEY_BYTES = 8
FRESHNESS_MODULO = 1 << 16
FRESHNESS_AHEAD_MAX = (FRESHNESS_MODULO >> 1) - 1    # a value 1..this ahead of the last is fresh
_M32 = 0xFFFFFFFF
_C_ROUNDS, _D_ROUNDS = 2, 4
_IV = (0, 0, 0x6C796765, 0x74656462)


class SecocError(ValueError):
    """A key file that cannot be read or holds no key of KEY_BYTES bytes."""


def _rotl(x: int, b: int) -> int:
    return ((x << b) | (x >> (32 - b))) & _M32


def _rounds(v: list[int], n: int) -> None:
    v0, v1, v2, v3 = v
    for _ in range(n):
        v0 = (v0 + v1) & _M32
        v1 = _rotl(v1, 5) ^ v0
        v0 = _rotl(v0, 16)
        v2 = (v2 + v3) & _M32
        v3 = _rotl(v3, 8) ^ v2
        v0 = (v0 + v3) & _M32
        v3 = _rotl(v3, 7) ^ v0
        v2 = (v2 + v1) & _M32
        v1 = _rotl(v1, 13) ^ v2
        v2 = _rotl(v2, 16)
    v[:] = (v0, v1, v2, v3)


def halfsiphash24(key: bytes, msg: bytes) -> int:
    """The 32-bit HalfSipHash-2-4 tag of msg (the reference's output bytes, little-endian)."""
    if len(key) != KEY_BYTES:
        raise SecocError(f"HalfSipHash key of {len(key)} bytes; it takes {KEY_BYTES}")
    k0, k1 = struct.unpack("<II", key)
    v = [_IV[0] ^ k0, _IV[1] ^ k1, _IV[2] ^ k0, _IV[3] ^ k1]
    full = len(msg) & ~3
    for (m,) in struct.iter_unpack("<I", msg[:full]):
        v[3] ^= m
        _rounds(v, _C_ROUNDS)
        v[0] ^= m
    b = (len(msg) & 0xFF) << 24
    for i, byte in enumerate(msg[full:]):
        b |= byte << (8 * i)
    v[3] ^= b
    _rounds(v, _C_ROUNDS)
    v[0] ^= b
    v[2] ^= 0xFF
    _rounds(v, _D_ROUNDS)
    return v[1] ^ v[3]


def load_key(path: str | Path) -> bytes:
    """The key of a key file: its first line that is not empty or a '#' comment, 2 * KEY_BYTES
    hex digits (key[0] first), as vecu's --auth-key reads it."""
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as e:
        raise SecocError(f"key file {str(path)!r}: cannot be read ({e.strerror})") from None
    text = next((ln.strip() for ln in lines if ln.strip() and not ln.lstrip().startswith("#")), "")
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES or len(text) != 2 * KEY_BYTES:
        raise SecocError(f"key file {str(path)!r}: expected a line of {2 * KEY_BYTES} hex digits "
                         f"(a {KEY_BYTES}-byte key), got {text[:40]!r}")
    return key


def frame_bytes(fid: int, data: bytes) -> bytes:
    """A frame as the MAC reads it: ID low byte, ID high byte, the payload."""
    return bytes((fid & 0xFF, (fid >> 8) & 0xFF)) + bytes(data)


def freshness_bytes(freshness: int) -> bytes:
    return struct.pack("<H", freshness % FRESHNESS_MODULO)


class Verdict(enum.Enum):
    """A window's verdict (firmware/core/auth.h's auth_result_t)."""
    OK = "ok"
    UNVERIFIED = "unverified"       # no match, frames of the window lost: nothing can be said
    FAIL = "fail"                   # no match with the window complete: a masquerade or a forged tag
    REPLAY = "replay"               # a freshness value that answers nothing current
    MISSING = "missing"             # the frames of miss_windows windows without a verified one


class WindowMac:
    """A sender's running window: absorb() each frame sent, seal() the tag with the freshness."""

    def __init__(self, key: bytes) -> None:
        self.key = key
        self._buf = bytearray()

    def absorb(self, fid: int, data: bytes) -> None:
        self._buf += frame_bytes(fid, data)

    def seal(self, freshness: int) -> int:
        """The window's tag; a new window starts."""
        tag = halfsiphash24(self.key, bytes(self._buf) + freshness_bytes(freshness))
        self._buf.clear()
        return tag


class WindowVerifier:
    """A receiver's window (auth.c's policy): absorb() every frame accepted from the sender,
    check() each of its MAC frames. per_window: the frames of each ID one window holds.
    check(expected=F) takes only freshness F (a challenge the receiver set: the plant checks the
    ECU's echo of its own PLANT_Auth); without it a freshness 1..FRESHNESS_AHEAD_MAX ahead of the
    last verified one (any before the first) is fresh."""

    def __init__(self, key: bytes, per_window: Mapping[int, int], miss_windows: int) -> None:
        self.key = key
        self.per_window = dict(per_window)
        self.miss_frames = miss_windows * sum(self.per_window.values())
        self._buf = bytearray()
        self._count = {fid: 0 for fid in self.per_window}
        self.since_ok = 0
        self.fresh: int | None = None
        self.blocked = False

    def restart_window(self) -> None:
        self._buf.clear()
        self._count = {fid: 0 for fid in self.per_window}

    def absorb(self, fid: int, data: bytes) -> Verdict | None:
        """Add an accepted frame; Verdict.MISSING (once, then blocked) when it completes
        miss_windows windows of frames without a verified one."""
        if fid not in self._count:
            raise SecocError(f"frame 0x{fid:03X} is not one of the window's IDs "
                             f"{', '.join(f'0x{i:03X}' for i in self.per_window)}")
        self._buf += frame_bytes(fid, data)
        self._count[fid] += 1
        if self.since_ok < self.miss_frames:
            self.since_ok += 1
            if self.since_ok == self.miss_frames:
                self.blocked = True
                return Verdict.MISSING
        return None

    def check(self, tag: int, freshness: int, expected: int | None = None) -> Verdict:
        if expected is not None:
            stale = freshness != expected or freshness == self.fresh
        else:
            stale = self.fresh is not None and not 1 <= (freshness - self.fresh) % FRESHNESS_MODULO <= FRESHNESS_AHEAD_MAX
        if stale:
            self.blocked = True
            return Verdict.REPLAY
        if halfsiphash24(self.key, bytes(self._buf) + freshness_bytes(freshness)) == tag:
            verdict = Verdict.OK
            self.fresh, self.blocked, self.since_ok = freshness, False, 0
        elif all(self._count[fid] >= n for fid, n in self.per_window.items()):
            verdict = Verdict.FAIL
            self.blocked = True
        else:
            verdict = Verdict.UNVERIFIED
        self.restart_window()
        return verdict
