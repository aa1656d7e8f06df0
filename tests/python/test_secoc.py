"""The aggregated MAC in Python (plant_sim.bus.secoc): HalfSipHash-2-4 on the reference's published
vectors (the file firmware/core/mac.c is checked against too, tests/firmware/test_auth.c), the
window policy of firmware/core/auth.c, the key file, and the DBC's frames and budget."""
import csv

import pytest

from plant_sim.bus import secoc
from plant_sim.bus.codec import Codec
from plant_sim.bus import trace
from plant_sim.paths import ROOT
from plant_sim.physics.sensors import STRUT_SIGNALS

VECTORS = ROOT / "tests" / "vectors" / "mac" / "halfsiphash24_32.csv"
KEY07 = bytes(range(8))


def _vectors():
    rows = [r for r in VECTORS.read_text().splitlines() if r and not r.startswith("#")]
    return [(int(r["len"]), bytes.fromhex(r["tag"])) for r in csv.DictReader(rows)]


def test_halfsiphash_matches_every_published_vector():
    vec = _vectors()
    assert [n for n, _ in vec] == list(range(64))
    for n, want in vec:
        assert secoc.halfsiphash24(KEY07, bytes(range(n))).to_bytes(4, "little") == want, n


def test_a_wrong_key_length_is_refused():
    with pytest.raises(secoc.SecocError, match="8"):
        secoc.halfsiphash24(b"short", b"")


def test_the_rig_key_file_loads_and_bad_files_name_the_problem(tmp_path):
    key = secoc.load_key(ROOT / "plant_sim" / "hil" / "secoc_test.key")
    assert len(key) == secoc.KEY_BYTES
    bad = tmp_path / "k"
    bad.write_text("# comment\n0011\n")
    with pytest.raises(secoc.SecocError, match="16 hex digits"):
        secoc.load_key(bad)
    bad.write_text("zz" * 8 + "\n")
    with pytest.raises(secoc.SecocError, match="16 hex digits"):
        secoc.load_key(bad)
    with pytest.raises(secoc.SecocError, match="cannot be read"):
        secoc.load_key(tmp_path / "none")


# a reading per strut channel (SI), 0 for a channel added later: the window is any valid traffic
READING = {"body_accel": 0.1, "wheel_accel": 1.0, "height": 0.001, "pressure_a": 5e6, "pressure_b": 5e6}


def _window(k0, n=20, forge=False):
    codec = Codec()
    values = [READING.get(ch, 0.0) for ch in STRUT_SIGNALS]
    out = []
    for k in range(k0, k0 + n):
        frames = codec.encode_sensor_frames(values, k & 0xF)
        if forge:
            fid, data = frames[0]
            frames[0] = (fid, data[:2] + bytes((data[2] ^ 1,)) + data[3:])
        out += frames
    return out


def _verifier(key):
    return secoc.WindowVerifier(key, {trace.ID_CHS: 20, trace.ID_ACT: 20}, miss_windows=8)


def test_windows_verify_a_masquerade_fails_a_replay_is_stale():
    key = bytes.fromhex("3a915c07e244b86d")
    tx, rx = secoc.WindowMac(key), _verifier(key)
    for w in range(3):
        for fid, data in _window(20 * w):
            tx.absorb(fid, data)
            assert rx.absorb(fid, data) is None
        tag = tx.seal(w)
        assert rx.check(tag, w) is secoc.Verdict.OK
    assert rx.check(tag, 2) is secoc.Verdict.REPLAY and rx.blocked
    # the plant's frames go out, the ECU gets a masquerader's chassis frames: complete, no match
    for (fid, data), (ffid, fdata) in zip(_window(60), _window(60, forge=True)):
        tx.absorb(fid, data)
        rx.absorb(ffid, fdata)
    assert rx.check(tx.seal(3), 3) is secoc.Verdict.FAIL and rx.blocked
    # a lost frame: nothing can be said, not blocked by it; then a good window unblocks
    frames = _window(80)
    for i, (fid, data) in enumerate(frames):
        tx.absorb(fid, data)
        if i != 9:
            rx.absorb(fid, data)
    assert rx.check(tx.seal(4), 4) is secoc.Verdict.UNVERIFIED
    for fid, data in _window(100):
        tx.absorb(fid, data)
        rx.absorb(fid, data)
    assert rx.check(tx.seal(5), 5) is secoc.Verdict.OK and not rx.blocked


def test_a_stripped_mac_blocks_after_the_miss_bound_and_a_challenge_must_be_echoed():
    key = bytes(8)
    rx = _verifier(key)
    got = [rx.absorb(fid, data) for w in range(8) for fid, data in _window(20 * w)]
    assert got[-1] is secoc.Verdict.MISSING and got.count(secoc.Verdict.MISSING) == 1 and rx.blocked
    with pytest.raises(secoc.SecocError, match="0x080"):
        rx.absorb(trace.ID_CMD, bytes(7))
    ecu = secoc.WindowVerifier(key, {trace.ID_CMD: 1}, miss_windows=8)
    tx = secoc.WindowMac(key)
    tx.absorb(trace.ID_CMD, bytes(7))
    ecu.absorb(trace.ID_CMD, bytes(7))
    tag = tx.seal(7)
    assert ecu.check(tag, 7, expected=8) is secoc.Verdict.REPLAY
    assert ecu.check(tag, 7, expected=7) is secoc.Verdict.OK
    assert ecu.check(tag, 7, expected=7) is secoc.Verdict.REPLAY       # answered already


def test_the_dbc_owns_the_mac_frames_and_the_budget_holds():
    codec = Codec()
    for name, tag, fresh in (("PLANT_Auth", "PAU_Tag", "PAU_Freshness"), ("ECU_Auth", "EAU_Tag", "EAU_Freshness")):
        m = codec.db.get_message_by_name(name)
        assert (m.length, m.cycle_time) == (6, 20)
        fid, data = codec.encode_frame(name, {tag: 0x89ABCDEF, fresh: 0x1234})
        assert data == bytes.fromhex("efcdab893412")      # the tag's bytes in order, freshness LE
    assert not codec.is_protected(codec.db.get_message_by_name("PLANT_Auth").frame_id)
    assert round(trace.nominal_bits_per_s() / trace.BITRATE * 100.0, 2) == 40.00
