"""The plant node's side of the aggregated MAC (plant_sim.hil.node with a key, plant_sim.bus.secoc)
over python-can's `virtual` bus against the fixed-point core stepped as vecu --auth-key steps it:
the port verifies each PLANT_Auth over the frames the core accepted, calls the core's
ecu_auth_fault before every step while blocked, and answers with ECU_Auth over its commands (the
verifier here is the Python implementation; vecu's C one is the same policy, firmware/core/auth.c,
tests/firmware/test_auth.c, and meets the node in tests/hil/test_attacks.py)."""
from __future__ import annotations

import os

import can
import pytest

from plant_sim.bus import secoc
from plant_sim.bus.codec import Codec
from plant_sim.bus.trace import ID_ACT, ID_CHS, ID_CMD, ID_PLANT_AUTH
from plant_sim.control import supervisor
from plant_sim.control.fxcore import FxCore
from plant_sim.hil import node as nodemod
from plant_sim.hil.rig import SECOC_TEST_KEY
from plant_sim.physics import roads

from test_node_checks import _drive as node_checks_drive
from test_node_virtual import LockstepPort

ROAD = "iso8608:C:20:1:1"
STEPS = 400
KEY = secoc.load_key(SECOC_TEST_KEY)


class AuthPort(LockstepPort):
    """vecu --auth-key's order on a python-can bus: accepted frames to the verifier, PLANT_Auth
    checked on arrival, the step, its commands to the ECU's window, ECU_Auth after the step that
    follows a PLANT_Auth that was not a replay."""

    def __init__(self, bus: can.BusABC, core: FxCore) -> None:
        super().__init__(bus, core)
        self.rx = secoc.WindowVerifier(KEY, {ID_CHS: 20, ID_ACT: 20}, supervisor.load().rx.auth_miss_windows)
        self.tx = secoc.WindowMac(KEY)
        self.codec = Codec()
        self.verdicts: list[tuple[int, secoc.Verdict]] = []
        self.reply: int | None = None
        self.auth_sent = 0

    def before_step(self, k: int) -> None:
        if self.rx.blocked:              # vecu: ecu_auth_fault before every step while blocked
            self.core.auth_fault()

    def on_step(self, k: int, txs: list[can.Message]) -> None:
        for tx in txs:
            if tx.arbitration_id == ID_CMD:
                self.tx.absorb(ID_CMD, bytes(tx.data))
        if self.reply is not None:
            self.bus.send(self.codec.encode("ECU_Auth", {"EAU_Tag": self.tx.seal(self.reply),
                                                         "EAU_Freshness": self.reply}))
            self.reply = None
            self.auth_sent += 1

    def on_frame(self, msg: can.Message, k: int) -> bool:
        if msg.arbitration_id != ID_PLANT_AUTH:
            return False
        d = self.codec.decode_frame(ID_PLANT_AUTH, bytes(msg.data))
        v = self.rx.check(int(d["PAU_Tag"]), int(d["PAU_Freshness"]))
        self.verdicts.append((k + 1, v))
        if v is not secoc.Verdict.REPLAY:
            self.reply = int(d["PAU_Freshness"])
        return True

    def on_accepted(self, msg: can.Message) -> None:
        self.rx.absorb(msg.arbitration_id, bytes(msg.data))


def _drive(faults=None, attacker: str | None = None):
    res, logs, _, port, _ = node_checks_drive(attacker, STEPS, faults, AuthPort, KEY)
    return res, port, logs


def test_genuine_windows_verify_both_ways():
    res, port, _ = _drive()
    c = res["counters"]
    assert c["sent_auth"] == STEPS // 20 == len(port.verdicts)
    assert [v for _, v in port.verdicts] == [secoc.Verdict.OK] * (STEPS // 20)
    assert [k for k, _ in port.verdicts] == list(range(19, STEPS, 20))    # after sample 20 n + 19
    # every ECU_Auth answered the newest PLANT_Auth over the commands the node accepted
    assert c["rx_frames_ECU_Auth"] == c["rx_auth_ok"] == STEPS // 20
    assert c["rx_auth_fail"] == c["rx_auth_replay"] == c["rx_auth_unverified"] == 0


def test_impersonated_chassis_frames_fail_their_window_at_its_end():
    """The genuine PLANT_Chassis withheld and a forged one in its place (same counter, valid CRC):
    the E2E stream is perfect, the core accepts every frame; each window of the attack fails at
    its PLANT_Auth, the ones before and after verify."""
    res, port, _ = _drive([dict(kind="impersonate", start=0.1, end=0.2, target="chassis")])
    assert port.rejected == 0
    got = {k: v for k, v in port.verdicts}
    assert all(got[k] is secoc.Verdict.FAIL for k in range(119, 200, 20))
    assert all(got[k] is secoc.Verdict.OK for k in got if k < 100 or k >= 219)
    assert res["counters"]["attack_frames"] == 100


def test_replayed_plant_auth_is_rejected_by_freshness():
    res, port, _ = _drive([dict(kind="auth_replay", start=0.1, end=0.2)])
    rep = [k for k, v in port.verdicts if v is secoc.Verdict.REPLAY]
    assert rep == list(range(119, 200, 20))            # one per window of the attack, each caught
    assert all(v is secoc.Verdict.OK for _, v in port.verdicts if _ not in rep)
    assert res["counters"]["sent_auth"] == STEPS // 20 + len(rep)
    # the ECU answered only the genuine ones: the node saw no replayed ECU_Auth
    assert res["counters"]["rx_auth_ok"] == STEPS // 20 and res["counters"]["rx_auth_replay"] == 0


def test_a_second_sender_of_valve_commands_fails_the_ecus_tag_at_the_plant():
    """A masquerader of ECU_ValveCmd (the next counter before the ECU's answer): the node takes
    its frame into the ECU's window, the ECU's tag does not match: counted and reported."""
    res, _, logs = _drive(attacker="masquerade")
    c = res["counters"]
    assert c["rx_auth_fail"] > 0 and c["rx_auth_ok"] >= 100 // 20 - 1
    assert any(e["event"] == "auth_ecu_fail" for e in res["events"])
    assert any("ECU_Auth fail" in s for s in logs)


def test_without_a_key_no_mac_frame_is_sent():
    node_kw = dict(channel=f"node-secoc-nokey-{os.getpid()}", interface="virtual", log=lambda s: None,
                   progress_s=0.0, ecu_timeout_s=0.05)
    node = nodemod.PlantNode("seed", roads.from_spec(ROAD), **node_kw)
    res = node.run(duration=0.05)
    assert res["counters"]["sent_auth"] == 0


def test_unknown_attack_kinds_still_list_the_new_ones():
    with pytest.raises(nodemod.FaultError, match="impersonate"):
        nodemod.parse_faults("impersonat:0:1")


def test_impersonation_meets_the_rigs_bounds_offline(tmp_path):
    """The HIL verdict of tests/hil/test_attacks.py on the virtual bus: a recorded trace of an
    impersonation judged by rig.fault_report against BOUND_AUTH_* (ST_FltAuth, strut passive,
    0 V, ACTIVE again), the fixed-point core's supervisor answering ecu_auth_fault."""
    from plant_sim.bus import trace
    from plant_sim.hil import rig
    from test_rig_analysis import Recorder
    faults = [dict(kind="impersonate", start=0.2, end=0.3, target="chassis")]
    channel = f"node-checks-{os.getpid()}-None-impersonate-AuthPort"      # _drive's channel
    rec_bus = can.Bus(interface="virtual", channel=channel)
    recorder = Recorder(rec_bus)
    recorder.start()
    try:
        res, port, _ = _drive(faults)
    finally:
        recorder.stop.set()
        recorder.join(5.0)
        rec_bus.shutdown()
    path = tmp_path / "trace.log"
    path.write_text("\n".join(recorder.lines) + "\n")
    fr = rig.fault_report(trace.read(path), nodemod.parse_faults(faults), res["rec"], res["events"])[0]
    print(f"\nimpersonate offline: detect {fr['detect_ms']} passive {fr['passive_ms']} 0 V {fr['zero_v_ms']} "
          f"recover {fr['recover_ms']} ms (bounds {fr['bounds_ms']})")
    assert fr["ok"], fr
    # ACTIVE up to the first attacked window's PLANT_Auth (the step of sample 219 leaves it: the
    # next ECU_Status, 220, says so); the ride scheduler may have had the bypass open before
    assert fr["left_active_ms"] == 20 and fr["detect_ms"] == 20
    assert [v for k, v in port.verdicts if 200 <= k < 300] == [secoc.Verdict.FAIL] * 5


@pytest.mark.parametrize("fault", [dict(kind="counter_skip", start=0.1, end=0.2, target="chassis", step=2),
                                   dict(kind="sparse", start=0.1, end=0.2, target="chassis", every=3)])
def test_a_broken_senders_own_frames_still_verify(fault):
    """The plant's tag covers the frames it sent, as sent: a sender skipping counters or sending 1
    of 3 frames is the E2E checks' to judge; its MAC windows verify (no frame of it was forged),
    and no window fails (the window where the counter falls back after a skip has a frame the
    core rejected: unverified)."""
    _, port, _ = _drive([fault])
    got = dict(port.verdicts)
    assert len(got) == STEPS // 20 and secoc.Verdict.FAIL not in got.values()
    assert all(got[k] is secoc.Verdict.OK for k in range(119, 200, 20))
