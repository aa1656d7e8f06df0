"""The attacks of issue 14 on the bus (one lockstep drive, scenarios.ATTACKS): a masquerading sender
of PLANT_Chassis (with the counter the ECU expects next, and one counter ahead of it), one +8-counter frame before each genuine one, counters +2 / +3 forever, 2 of 3
frames lost, a sender at 1/3 rate, a replay of old valid frames, random data on ECU_ValveCmd, a
flood of random RIG_Tick frames, a sender without the key in the genuine PLANT_Chassis' place
(impersonate: only the aggregated MAC tells), a replayed PLANT_Auth and a restarted tick index.

Everything is read from the recorded trace: ECU_Status decoded with the project's codec, flags by
their DBC names (plant_sim.bus.flags), judged by plant_sim.hil.rig.fault_report against its bounds
(BOUND_*, BOUND_E2E_* for the E2E escalation: docs/firmware-core.md "E2E policy"). The simulated
step of each frame is the index of the newest genuine RIG_Tick (the ones the plant node sent, by
its schedule: forged ticks are left out, a restarted index is counted on), so the flood and the
restart do not move the clock the report reads. Where the core's trade-off says an attack does not
lead to the safe state (+8 before each genuine frame), that is what is asserted: ACTIVE throughout,
every genuine frame accepted (no timeout, gap or E2E flag on the row)."""
import json

import numpy as np
import pytest

import scenarios
from conftest import needs_vcan, vecu_path, PARAMS, ROOT

pytestmark = needs_vcan

NAME = "test-attacks"
IDS = [f"{a['kind']}-{a.get('target', 'both')}" for a in scenarios.ATTACKS]
REPORT_TAIL_MS = 60      # fault_report's window after a fault's end (flags_seen, 0 V, left ACTIVE)


@pytest.fixture(scope="module")
def attacks():
    from plant_sim.bus import trace
    from plant_sim.hil import node as nodemod
    from plant_sim.hil import rig
    out = ROOT / "build" / "hil" / NAME
    rig.run(params=PARAMS, road=scenarios.ROAD, vecu=vecu_path(), name=NAME, analysis=False,
            duration=scenarios.ATTACK_DRIVE_S, faults=scenarios.ATTACKS, progress_s=1.0, latest=False)
    report = rig.analyse_dir(out, plots=False, offline=False, latest=False)
    faults = nodemod.parse_faults(scenarios.ATTACKS)
    tr = trace.read(out / "trace.log")
    gen, n_ticks, forged = rig.genuine_ticks(tr, faults)
    rec = dict(np.load(out / "plant.npz"))
    node = json.loads((out / "node.json").read_text())
    # the rig's own report, judged on the genuine ticks in the windows the ECU met
    # (rig.judged_windows: a flood from its first forged frame to its last one or the ECU's
    # catching up, whichever is later)
    freps = report["hil"]["faults"]
    for fr in freps:
        print(f"\nattack {fr['kind']:<12} {fr['target']:<8} {fr['start_ms']}-{fr['end_ms']} ms: detect "
              f"{fr.get('detect_ms')} ms, left ACTIVE {fr.get('left_active_ms')}, passive {fr.get('passive_ms')}, "
              f"0 V {fr.get('zero_v_ms')}, recovered {fr.get('recover_ms')} ms after the end (bounds "
              f"{fr['bounds_ms']}), flags seen {fr.get('flags_seen', 0):#x}: {'ok' if fr['ok'] else 'FAIL'}")
    return dict(report=report, trace=tr, gen=gen, n_ticks=n_ticks, forged=forged, freps=freps, rec=rec,
                node=node)


def _status(gen):
    """(step, ST_State, fault word) of every E2E-valid ECU_Status of the genuine-tick trace."""
    from plant_sim.bus.codec import Codec
    from plant_sim.bus.flags import word
    from plant_sim.bus.trace import ID_STATUS, sim_step_tags
    codec = Codec()
    out = []
    for f, k in zip(gen.frames, sim_step_tags(gen)):
        if f.id == ID_STATUS and codec.frame_ok(f.id, f.data):
            d = codec.decode_frame(f.id, f.data)
            out.append((int(k), int(d["ST_State"]), word(d)))
    return out


def _state(name):
    from plant_sim.dbcfile import value_table
    return next(k for k, v in value_table("ECU_Status", "ST_State").items() if v == name)


def _window(attacks, i):
    a = scenarios.ATTACKS[i]
    ks, ke = int(round(a["start"] * 1000)), int(round(a["end"] * 1000))
    return [s for s in _status(attacks["gen"]) if ks <= s[0] <= ke + REPORT_TAIL_MS]


def test_every_genuine_tick_found_and_the_flood_forged_some(attacks):
    c = attacks["node"]["counters"]
    assert attacks["n_ticks"] == c["sent_tick"] == c["samples"]
    forged = len(attacks["forged"])
    assert forged > 0
    # the plant node saw them too: a second sender of its own ID, reported (those its receive
    # queue did not drop during the floods, which it counts: rx_lost)
    seen = c["second_sender_frames"]["RIG_Tick"]
    assert 0 < seen <= forged <= seen + c["rx_lost"]


@pytest.mark.parametrize("i", range(len(scenarios.ATTACKS)), ids=IDS)
def test_attack_detected_named_safe_and_recovered(attacks, i):
    """rig.fault_report's verdict (flag within its bound, 0 V / strut passive or ACTIVE throughout
    as EXPECT says, ACTIVE again within its bound) on the genuine-tick trace, and the flag that
    names the input."""
    from plant_sim.bus.flags import FLAG
    a, fr = scenarios.ATTACKS[i], attacks["freps"][i]
    assert fr["kind"] == a["kind"]
    assert fr["ok"], fr
    seen = fr.get("flags_seen", 0)
    row = {"chassis": "CHS", "actuator": "ACT"}.get(a.get("target", "both"))
    names = {"masquerade": ["SEQ_CONFLICT", f"{row}_E2E"], "masquerade_lead": ["SEQ_CONFLICT", f"{row}_E2E"],
             "replay": ["SEQ_CONFLICT", f"{row}_E2E"],
             "counter_jump": ["COUNTER"], "counter_skip": [f"{row}_E2E"], "sparse": [f"{row}_E2E"],
             "slow": [f"{row}_E2E"], "tick_flood": ["TICK_BACK"], "tick_restart": ["TICK_BACK"],
             "cmd_flood": [], "impersonate": ["AUTH"], "auth_replay": ["AUTH"]}[a["kind"]]
    for name in names:
        assert seen & FLAG[name], (name, hex(seen))
    if row is not None:     # the other row's input is not blamed
        other = "ACT" if row == "CHS" else "CHS"
        assert not seen & (FLAG[f"{other}_E2E"] | FLAG[f"{other}_TIMEOUT"]), hex(seen)
    if fr["expect_zero_v"]:
        assert any(s == _state("FAILSAFE") for _, s, _ in _window(attacks, i))


def test_tick_flood_keeps_the_strut_passive(attacks):
    """From the first passive ECU_ValveCmd of the flood to the one that completes 5 at 0 V (frame
    order): no command closes the bypass while the valve ramps."""
    from plant_sim.bus.codec import Codec
    from plant_sim.bus.trace import ID_CMD, sim_step_tags
    i = next(j for j, a in enumerate(scenarios.ATTACKS) if a["kind"] == "tick_flood")
    fr = attacks["freps"][i]
    codec = Codec()
    gen = attacks["gen"]
    cmds = [codec.decode_frame(f.id, f.data) for f, k in zip(gen.frames, sim_step_tags(gen))
            if f.id == ID_CMD and k >= fr["start_ms"] and codec.frame_ok(f.id, f.data)]
    first = next(j for j, d in enumerate(cmds) if int(d["CMD_StrutActive"]) == 0)
    zero = next(j for j in range(first, len(cmds)) if all(float(d["CMD_Voltage"]) == 0.0 for d in cmds[j:j + 5]))
    assert not any(int(d["CMD_StrutActive"]) for d in cmds[first:zero + 5])


def test_tick_flood_leaves_no_backlog(attacks):
    """A full-rate flood of forged RIG_Tick (scenarios.ATTACKS, 5 kHz): vecu steps once per drain
    of queued ticks, so it has no queue of forged ticks to answer after the flood (before, at 1
    kHz, it answered them for 0.2-0.4 s and desynchronised lockstep): one command per genuine
    tick again within the qualification time of the last forged tick (rig.ecu_caught_up: no
    command beyond the genuine ticks; a late answer to the tick before is not one), every genuine
    tick answered or counted, and the flood reported by the node."""
    from plant_sim.hil import bounds, rig
    i = next(j for j, a in enumerate(scenarios.ATTACKS) if a["kind"] == "tick_flood")
    end = int(round(scenarios.ATTACKS[i]["end"] * 1000))
    caught = rig.ecu_caught_up(attacks["gen"], end)
    forged = len(attacks["forged"])
    c = attacks["node"]["counters"]
    print(f"\ntick flood: {forged} forged RIG_Tick on the bus, node saw "
          f"{c['second_sender_frames']['RIG_Tick']} (rx_lost {c['rx_lost']}); ECU one command per "
          f"tick again {caught - end} ms after the flood's end")
    assert forged > 250                        # 5 kHz for >= 100 ms of wall time: 500 nominal
    assert caught - end <= bounds.QUAL_MS / bounds.STEP_MS, caught - end
    assert c["second_sender_frames"]["RIG_Tick"] > 0


def test_counter_jump_before_each_genuine_frame_keeps_every_genuine_frame(attacks):
    """The documented trade-off: each +8 frame rejected (COUNTER), the genuine stream accepted, so
    the row neither times out nor loses a sample nor reaches E2E ERROR: ACTIVE throughout."""
    from plant_sim.bus.flags import FLAG
    i = next(j for j, a in enumerate(scenarios.ATTACKS) if a["kind"] == "counter_jump")
    win = _window(attacks, i)
    assert win and all(s == _state("ACTIVE") for _, s, _ in win)
    bad = FLAG["CHS_TIMEOUT"] | FLAG["COUNTER_GAP"] | FLAG["CHS_E2E"] | FLAG["SEQ_CONFLICT"]
    assert not any(w & bad for _, _, w in win), [hex(w) for _, _, w in win]


def test_replay_is_not_blamed_on_the_actuator(attacks):
    """No OSC_PERSISTS, and DETUNED (latched until restart) not newly set by the replay."""
    from plant_sim.bus.flags import FLAG
    i = next(j for j, a in enumerate(scenarios.ATTACKS) if a["kind"] == "replay")
    ks = int(round(scenarios.ATTACKS[i]["start"] * 1000))
    before = [w for k, _, w in _status(attacks["gen"]) if k < ks][-1]
    win = _window(attacks, i)
    assert win and not any(w & FLAG["OSC_PERSISTS"] for _, _, w in win)
    assert all(w & FLAG["DETUNED"] == before & FLAG["DETUNED"] for _, _, w in win)


def ecu_commands(gen):
    """[(step, CMD_Counter, CMD_Voltage)] of the ECU's own ECU_ValveCmd frames in the genuine-tick
    trace: the E2E-valid frames within the DBC's ranges (the ECU clamps) that continue its alive
    counter (+1 per command, from its first one). A forged frame joins the chain only with exactly
    the expected counter, which E2E cannot tell from the ECU's (then it replaces the ECU's frame in
    the chain and the count stays right); the test checks the count against the ECU's own."""
    from plant_sim.bus.codec import Codec
    from plant_sim.bus.trace import ID_CMD, sim_step_tags
    from plant_sim.dbcfile import load_dbc
    codec = Codec()
    sigs = [sg for sg in load_dbc().get_message_by_frame_id(ID_CMD).signals
            if sg.minimum is not None and sg.maximum is not None]
    out, prev = [], None
    for f, k in zip(gen.frames, sim_step_tags(gen)):
        if f.id != ID_CMD or not codec.frame_ok(f.id, f.data):
            continue
        d = codec.decode_frame(f.id, f.data)
        ctr = int(d["CMD_Counter"])
        if all(sg.minimum <= float(d[sg.name]) <= sg.maximum for sg in sigs) and (
                prev is None or ctr == (prev + 1) & 0x0F):
            out.append((int(k), ctr, float(d["CMD_Voltage"])))
            prev = ctr
    return out


def test_random_valve_commands_are_applied_one_period_at_most(attacks):
    """Random data on ECU_ValveCmd: the plant node rejects what fails E2E, never applies a voltage
    beyond the DBC's range (the ECU clamps; the first run applied a forged 10.46 V), refuses a
    counter that does not follow the ECU's (a jump: one run applied a forged frame with a jumped
    counter and then the ECU's own answer one period late), and a forged command with exactly the
    expected counter that came before the ECU's answer (what E2E cannot tell apart,
    plant_sim.hil.node above ECHO_MAX_AGE) is applied for that one period only: the ECU's answer
    then repeats its counter and the node holds the passive path (no command applied). Every
    applied voltage is checked against the ECU's own commands (ecu_commands, the count of which
    is the ECU's count of commands sent) of the last ECHO_MAX_AGE ticks."""
    from plant_sim.dbcfile import load_dbc
    from plant_sim.hil import node as nodemod
    i = next(j for j, a in enumerate(scenarios.ATTACKS) if a["kind"] == "cmd_flood")
    a, c = scenarios.ATTACKS[i], attacks["node"]["counters"]
    ks, ke = int(round(a["start"] * 1000)), int(round(a["end"] * 1000))
    cmds = ecu_commands(attacks["gen"])
    ecus = attacks["report"]["hil"]["ecu"]
    assert len(cmds) == sum(e["tx_frames"] - e["tx_status"] - e.get("auth_sent", 0) for e in ecus)
    ecu_v: dict[int, set] = {}       # the ECU's voltages the node may apply at step k
    for k, _, v in cmds:
        for j in range(k, k + nodemod.ECHO_MAX_AGE + 1):
            ecu_v.setdefault(j, set()).add(v)
    assert c["rx_cmd_bad"] > 0
    v_max = load_dbc().get_message_by_name("ECU_ValveCmd").get_signal_by_name("CMD_Voltage").maximum
    rec = attacks["rec"]
    alive, u = rec["ecu_alive"], rec["u"]
    assert np.all(np.abs(u) <= v_max)
    forged = [k for k in range(ks, ke + REPORT_TAIL_MS) if alive[k] and float(u[k]) not in ecu_v.get(k, set())]
    print(f"\ncmd_flood: {c['rx_cmd_bad']} failed E2E, {c['rx_cmd_implausible']} beyond the DBC range, "
          f"{c['rx_cmd_counter_jumps']} counter jumps refused, {c['rx_cmd_repeated']} repeated, "
          f"{c.get('rx_cmd_behind', 0)} behind; {len(forged)} forged command(s) applied for one period at {forged}")
    for k in forged:
        assert not alive[k + 1], k
    # the clear error: every frame that failed E2E counted (above); a forged one that passed it (1
    # in 256: none in some runs) named by the node (a second sender, or a refused counter jump),
    # within the flood only
    from plant_sim.bus.codec import Codec
    from plant_sim.bus.trace import ID_CMD, sim_step_tags
    codec = Codec()
    passed_crc = sum(1 for f in attacks["gen"].frames if f.id == ID_CMD and codec.frame_ok(f.id, f.data))
    # up to the next attack: the tick flood after it makes the ECU answer forged ticks, which the
    # node names too (judged by the tick flood's own tests)
    k_next = min(int(round(b["start"] * 1000)) for b in scenarios.ATTACKS if b["start"] > a["start"])
    ev = [e["t"] for e in attacks["node"]["events"] if round(e["t"] * 1000) < k_next and (
          e["event"] == "cmd_counter_jump" or (e["event"] == "second_sender" and e["id"] == "ECU_ValveCmd"))]
    print(f"cmd_flood: {passed_crc - len(cmds)} forged frame(s) passed CRC-8; node events at {ev}")
    # cangen runs on the wall clock: in lockstep its frames can reach the bus past the scenario's
    # window in simulated time, so the window is the span of the frames that failed E2E
    bad = [int(k) for f, k in zip(attacks["gen"].frames, sim_step_tags(attacks["gen"]))
           if f.id == ID_CMD and not codec.frame_ok(f.id, f.data)]
    k0, k1 = min([ks, *bad]), max([ke, *bad])
    assert all(k0 <= round(t * 1000) <= k1 + REPORT_TAIL_MS for t in ev), (ev, k0, k1)
    assert not ev or passed_crc > len(cmds)                    # no false alarm
    assert ev or passed_crc == len(cmds) or c["rx_lost"], ev   # every forged one seen is named


def test_attack_run_trace_consistent(attacks):
    """Every frame the node and the ECU sent is in the trace and the trace lost nothing; the
    plant node accounts for every frame of its receive filter that it did not send: received
    (counted per ID) or dropped by its full receive queue in a flood (rx_lost). The checks the
    rig reports as not ok are the attacks' (forged RIG_Tick / ECU_ValveCmd in the trace, second
    senders, the node's queue overflow in the floods)."""
    from plant_sim.bus.trace import ID_ACT, ID_CHS, ID_CMD, ID_ECU_AUTH, ID_PLANT_AUTH, ID_STATUS, ID_TICK
    cons = attacks["report"]["hil"]["consistency"]
    # (the tick flood can fill the ECU's socket queue too: counted, ST_RxOverflow)
    attacked = {"second_senders", "ecu_cmd_sent_eq_trace", "ticks_sent_eq_trace", "node_rx_lost",
                "plant_cmd_received_eq_trace", "plant_status_received_eq_trace", "ecu_socket_overflow_drops",
                "plant_ecu_auth_received_eq_trace"}
    bad = {k: v for k, v in cons.items() if isinstance(v, dict) and not v["ok"] and k not in attacked}
    assert not bad, bad
    c = attacks["node"]["counters"]
    ids = (ID_CMD, ID_STATUS, ID_CHS, ID_ACT, ID_TICK, ID_ECU_AUTH, ID_PLANT_AUTH)
    on_bus = sum(1 for f in attacks["trace"].frames if f.id in ids and not f.ext)
    received = sum(v for k, v in c.items() if k.startswith("rx_frames_"))
    assert received + c["rx_lost"] == on_bus - (c["sent_chs"] + c["sent_act"] + c["sent_tick"] + c["sent_auth"])


def test_impersonation_fails_its_windows_and_the_strut_goes_passive(attacks):
    """A sender without the key in place of the genuine PLANT_Chassis (same counters, valid CRC: the
    E2E checks see a perfect stream, no E2E flag): each attacked window's PLANT_Auth fails, the
    first within the window + one frame, the next command passive; the valve at 0 V and the
    ECU ACTIVE again within the MAC's bounds (rig.fault_report, plant_sim.hil.bounds BOUND_AUTH_*);
    the ECU counts every verdict (ecu.json), the plant node every check of the ECU's tag."""
    from plant_sim.bus.flags import FLAG
    from plant_sim.hil.bounds import AUTH_WINDOW_MS
    i = next(j for j, a in enumerate(scenarios.ATTACKS) if a["kind"] == "impersonate")
    a, fr = scenarios.ATTACKS[i], attacks["freps"][i]
    ks, ke = int(round(a["start"] * 1000)), int(round(a["end"] * 1000))
    print(f"\nimpersonate: detect {fr['detect_ms']} ms, passive {fr['passive_ms']} ms, 0 V {fr['zero_v_ms']} ms, "
          f"ACTIVE again {fr['recover_ms']} ms after the end")
    assert fr["ok"], fr
    assert fr["passive_ms"] <= AUTH_WINDOW_MS + 1        # the window + its PLANT_Auth's step
    win = _window(attacks, i)
    assert not any(w & (FLAG["CHS_E2E"] | FLAG["SEQ_CONFLICT"] | FLAG["COUNTER"] | FLAG["CHS_TIMEOUT"])
                   for k, _, w in win if k < ke), "the E2E checks saw the impersonation"
    ecus = attacks["report"]["hil"]["ecu"]
    fails = sum(e.get("auth_fail", 0) for e in ecus)
    assert fails >= (ke - ks) // AUTH_WINDOW_MS            # every attacked window (and the masquerades')
    assert sum(e.get("auth_ok", 0) for e in ecus) > 0.5 * attacks["node"]["counters"]["sent_auth"]
    c = attacks["node"]["counters"]
    assert c["rx_auth_ok"] > 0.5 * c["sent_auth"]          # the ECU's own tags verify at the plant


def test_replayed_plant_auth_is_rejected_by_freshness(attacks):
    """A copy of the previous window's PLANT_Auth after each genuine one: rejected by freshness
    (counted: auth_replay), the inputs void until the next genuine window verifies, so the strut
    is passive for the attack and the ECU ACTIVE again within the MAC's recovery bound."""
    i = next(j for j, a in enumerate(scenarios.ATTACKS) if a["kind"] == "auth_replay")
    a, fr = scenarios.ATTACKS[i], attacks["freps"][i]
    assert fr["ok"], fr
    ecus = attacks["report"]["hil"]["ecu"]
    n = int(round((a["end"] - a["start"]) * 1000)) // 20
    assert sum(e.get("auth_replay", 0) for e in ecus) == n
