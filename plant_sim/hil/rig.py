"""HIL rig runner: vcan bus, candump trace, virtual ECU (C), plant node, scenario, report.

    python -m plant_sim.hil.rig [--params seed] [--road SPEC] [--duration S]
                            [--faults SPEC] [--realtime] [--mode tdc|open_loop] [--name NAME]

(`make hil` runs this through scripts/vm_run.sh, which boots a microVM when the host kernel has
no vcan.) A run directory build/hil/<run>/ gets:
  trace.log     candump -L of everything on the bus (cantools decode / canplayer compatible)
  metrics.json  the keys of `make sim` (plant_sim.sim.run_metrics) for the HIL closed loop under
                runs.hil, the offline references under runs.* (passive, tdc offline), plus
                hil.timing, hil.bus, hil.ecu, hil.node, hil.consistency, hil.faults
  *.png         time traces, force tracking, ECU state/faults
  ecu.log / ecu*.json / node.json / plant.npz   raw logs of each participant
and build/hil/latest points at it.

Fault kinds (see plant_sim.hil.node.Fault): drop, burst, crc, freeze, range, sensor, dlc (applied by
the plant node to its frames), babble (a foreign-ID flood from cangen), kill_ecu (SIGKILL of the
ECU at start, restart at end); the attacks of issue 14: masquerade, counter_jump, counter_skip,
sparse, slow, replay, tick_restart (the node), tick_flood, cmd_flood (cangen on RIG_Tick /
ECU_ValveCmd; docs/hil.md "Fault injection"). SPEC: 'burst:2.0:2.05:both,sensor:4:4.1:chassis' or JSON.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import ctypes
import hashlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from plant_sim.bus import trace as trace_mod
from plant_sim.bus.codec import Codec
from plant_sim.bus.flags import FLAG, word as fault_word
from plant_sim.bus import secoc
from plant_sim.bus.trace import (ID_ACT, ID_CHS, ID_CMD, ID_ECU_AUTH, ID_PLANT_AUTH, ID_STATUS, ID_TICK,
                                 TICK_PERIOD_S, Trace, sim_step_tags)
from plant_sim.control import design
from plant_sim import console
from plant_sim.hil.node import (RIG_FAULTS, SOCKETCAN, AdapterError, Fault, FaultError, FaultSpec,
                                PlantNode, add_bus_arguments, parse_faults)
from plant_sim.dbcfile import load_dbc
from plant_sim.paths import PARAMS_DIR, ROOT
from plant_sim.physics import roads
from plant_sim.physics.params import Params, load_params, param_sets, resolve as resolve_params
from plant_sim.physics.roads import Road
from plant_sim.sim import closed_loop as sim
from plant_sim.sim import metrics as mt
from plant_sim.sim import scorecard
from plant_sim.hil import strut_faults
from plant_sim.hil import targets as hil_targets
from plant_sim.hil.bounds import (BOUND_AUTH_DETECT_MS, BOUND_AUTH_PASSIVE_MS, BOUND_AUTH_RECOVER_MS,
                                  BOUND_AUTH_ZERO_V_MS, BOUND_DETECT_MS, BOUND_DETUNE_MS, BOUND_E2E_SHARE_MS,
                                  BOUND_E2E_SHARE_PASSIVE_MS, BOUND_E2E_SHARE_RECOVER_MS,
                                  BOUND_E2E_SHARE_ZERO_V_MS, BOUND_E2E_TALLY_RECOVER_MS, BOUND_PASSIVE_MS,
                                  BOUND_RECOVER_MS, BOUND_ZERO_V_MS, TIMEOUT_MS as RX_TIMEOUT_MS)
from plant_sim.sim.plots import pyplot, save_figure

BUILD = ROOT / "build"
HIL_OUT = BUILD / "hil"
# the rig's test key of the aggregated MAC (PLANT_Auth / ECU_Auth), given to vecu (--auth-key) and
# to the plant node: public, for the rig only (a deployment's key lives in a secure element)
SECOC_TEST_KEY = ROOT / "plant_sim" / "hil" / "secoc_test.key"

# make hil's road: ISO 8608 class C at 20 m/s, 10 s, road seed 1 (a tuning seed, README)
DEFAULT_ROAD = "iso8608:C:20:10:1"

# Safe-state ride (issue 11): over a fault's safe-state window (from its 0 V step, strut passive,
# to the fault's end) RMS sprung acceleration and RMS tyre deflection within this share of the
# passive car's on the same road window (offline, same plant, started from the HIL car's state).
SAFE_RIDE_TOL = 0.10
SAFE_RIDE_MIN_MS = 200      # shorter windows are not rated (RMS over a few wheel-hop periods)

# What each fault must make the ECU report, whether the ECU must go to 0 V (passive), and the
# bounds where they are not BOUND_DETECT_MS, BOUND_PASSIVE_MS, BOUND_ZERO_V_MS, BOUND_RECOVER_MS;
# degrades: leaves ACTIVE (strut passive) without a required 0 V (qualification restarts at once).
_E2E_SHARE: dict[str, Any] = dict(flags=FLAG["CHS_E2E"] | FLAG["ACT_E2E"], zero_v=True, detect_ms=BOUND_E2E_SHARE_MS,
                  passive_ms=BOUND_E2E_SHARE_PASSIVE_MS, zero_v_ms=BOUND_E2E_SHARE_ZERO_V_MS,
                  recover_ms=BOUND_E2E_SHARE_RECOVER_MS)
_MAC_RECOVER_MS = max(BOUND_E2E_TALLY_RECOVER_MS, BOUND_AUTH_RECOVER_MS)
EXPECT: dict[str, dict[str, Any]] = {
    "drop": dict(flags=FLAG["COUNTER_GAP"], zero_v=False),      # tolerated: up to 2 lost in a row
    "burst": dict(flags=FLAG["CHS_TIMEOUT"] | FLAG["ACT_TIMEOUT"], zero_v=True),
    "crc": dict(flags=FLAG["CRC"], zero_v=True),
    "freeze": dict(flags=FLAG["COUNTER"], zero_v=True),
    "range": dict(flags=FLAG["IMPLAUSIBLE"], zero_v=True),
    "sensor": dict(flags=FLAG["CHS_SENSOR"] | FLAG["ACT_SENSOR"], zero_v=True),
    "dlc": dict(flags=FLAG["DLC"], zero_v=True),
    "babble": dict(flags=0, zero_v=False),                      # filtered out by the kernel
    "kill_ecu": dict(flags=0, zero_v=True),                     # plant goes passive itself
    # an actuator the design did not cover: the oscillation monitor de-tunes, the ECU stays
    # ACTIVE, and the level is the actuator's (latched until restart: nothing to recover)
    "actuator": dict(flags=FLAG["DETUNED"], zero_v=False, latched=True, detect_ms=BOUND_DETUNE_MS),
    # the attacks of issue 14 (docs/firmware-core.md, E2E policy): a second sender of the row's
    # ID, a replay in the counter window: a sequence conflict, the row's E2E ERROR at once
    # (with the rig's key the windows holding an accepted forged frame fail their MAC too, and the
    # ECU qualifies again only after a verified window: the later of the two recoveries)
    "masquerade": dict(flags=FLAG["SEQ_CONFLICT"], zero_v=True, recover_ms=_MAC_RECOVER_MS),
    # ... ahead of the genuine stream: the genuine frame is then behind the newest counter, also a
    # sequence conflict (rx.c; before, the core followed the attacker, ACTIVE on its data)
    "masquerade_lead": dict(flags=FLAG["SEQ_CONFLICT"], zero_v=True, recover_ms=_MAC_RECOVER_MS),
    "replay": dict(flags=FLAG["SEQ_CONFLICT"], zero_v=True, recover_ms=_MAC_RECOVER_MS),
    # one out-of-window frame before each genuine one: rejected (COUNTER), every genuine frame
    # accepted, no fail-safe (the documented trade-off)
    "counter_jump": dict(flags=FLAG["COUNTER"], zero_v=False),
    # persistent loss, skipped counters, a slow sender: escalation by the lost-sample and
    # frame-rate shares (the row's own E2E flag: CHS_E2E or ACT_E2E by target)
    "counter_skip": _E2E_SHARE,
    "sparse": _E2E_SHARE,
    "slow": _E2E_SHARE,
    # the step trigger goes back: a clock fault (rows forgotten, qualification restarts); ticks
    # forged at random also leap the clock ahead (the rows time out)
    "tick_restart": dict(flags=FLAG["TICK_BACK"], zero_v=False, degrades=True),
    "tick_flood": dict(flags=FLAG["TICK_BACK"], zero_v=True),
    # random data on ECU_ValveCmd: not the ECU's input (its filter drops it); the plant node's
    # checks reject it (E2E, counter, echo)
    "cmd_flood": dict(flags=0, zero_v=False),
    # a sender without the key in place of the genuine one (perfect E2E stream), and a replayed
    # PLANT_Auth: the aggregated MAC's verdicts (the rig runs vecu with its test key)
    "impersonate": dict(flags=FLAG["AUTH"], zero_v=True, detect_ms=BOUND_AUTH_DETECT_MS,
                        passive_ms=BOUND_AUTH_PASSIVE_MS, zero_v_ms=BOUND_AUTH_ZERO_V_MS,
                        recover_ms=BOUND_AUTH_RECOVER_MS),
    "auth_replay": dict(flags=FLAG["AUTH"], zero_v=True, detect_ms=BOUND_AUTH_DETECT_MS,
                        passive_ms=BOUND_AUTH_PASSIVE_MS, zero_v_ms=BOUND_AUTH_ZERO_V_MS,
                        recover_ms=BOUND_AUTH_RECOVER_MS),
}


def _strut_expect(kind: str) -> dict[str, Any]:
    """A strut-sensor fault (plant_sim.hil.strut_faults): the ECU's sensor monitor detects it
    within its latency, which takes the RX timeout's place in the supervisor's bounds; then the
    reaction to any invalid input. Latched until the ECU restarts (no recovery)."""
    extra = strut_faults.campaign_latency_ms(kind) - RX_TIMEOUT_MS
    return dict(flags=FLAG["CHS_SENSOR"] | FLAG["ACT_SENSOR"], zero_v=True, latched=True,
                detect_ms=BOUND_DETECT_MS + extra, passive_ms=BOUND_PASSIVE_MS + extra,
                zero_v_ms=BOUND_ZERO_V_MS + extra)


EXPECT.update({k: _strut_expect(k) for k in strut_faults.STRUT_FAULT_KINDS})


class RigError(RuntimeError):
    """The rig cannot run (no vcan, no virtual ECU, a participant did not start, not SocketCAN)."""


def log(msg: str) -> None:
    print(f"rig: {msg}", file=sys.stderr, flush=True)


def iface_up(iface: str) -> bool:
    try:
        return Path(f"/sys/class/net/{iface}/type").read_text().strip() == "280"
    except OSError:
        return False


# cangen floods: babble on a foreign ID (its `id`, default 050), the attacks on RIG_Tick and ECU_ValveCmd
FLOOD_IDS: dict[str, int | None] = {"babble": None, "tick_flood": ID_TICK, "cmd_flood": ID_CMD}
# steps after a tick flood's window in which its traces are looked for: frames cangen sent before
# the rig stopped it, the ECU's answers to forged ticks
FLOOD_TAIL_STEPS = 500


def _dlc(fid: int) -> int:
    """The DBC's length of frame `fid` (8 for an ID the DBC does not have)."""
    try:
        return int(load_dbc().get_message_by_frame_id(fid).length)
    except KeyError:
        return 8


VCAN_PREFIX = "vcan"     # channels the rig may create as virtual CAN (ip link add ... type vcan)


def ensure_iface(iface: str) -> None:
    if iface_up(iface):
        subprocess.run(["ip", "link", "set", "up", iface], check=False)
        return
    if not iface.startswith(VCAN_PREFIX):     # a real adapter's interface is not made up here
        raise RigError(f"no SocketCAN interface {iface!r}; with a USB adapter: sudo ip link set {iface} "
                       f"type can bitrate {int(trace_mod.BITRATE)} sample-point 0.875 && sudo ip link set {iface} up "
                       f"(docs/flashing.md); --channel vcanN makes a virtual bus")
    r = subprocess.run(["ip", "link", "add", "dev", iface, "type", "vcan"], capture_output=True, text=True)
    if r.returncode != 0:
        raise RigError(f"cannot create {iface} ({r.stderr.strip()}); this kernel has no vcan. "
                       f"Run through scripts/vm_run.sh (make hil does), which boots a microVM.")
    subprocess.run(["ip", "link", "set", "up", iface], check=True)
    log(f"created {iface} (ip link add dev {iface} type vcan)")


# Lockstep inside the microVM only: niceness of the ECU and candump against the plant node (0).
# On the one emulated CPU every frame the node sends wakes the ECU and candump, and at equal
# priority each wake-up preempts the node (3 ECU + 4 candump context switches per 1 ms step).
# Niced, they run when the node blocks on the command: the ECU about once per step with its frames
# queued, candump in batches (its receive buffer, 8 MiB asked, holds the backlog; any loss shows
# as a DROPCOUNT line and fails the trace check). The total work is the same, the context
# switches are fewer. Simulated time and every frame are unchanged; real time keeps equal
# priorities, and so does a native run (candump's buffer is capped by rmem_max there). candump at
# nice 15 fell behind by more than its buffer on 10 s drives (2026-12-16, kernel 6.1.0-58: 1137
# frames dropped, trace check failed); at nice 10, the ECU's, it keeps up at the same speed.
LOCKSTEP_NICE = {"ecu": 10, "candump": 10}


def _lockstep_nice(pid: int, nice: int) -> None:
    try:
        os.setpriority(os.PRIO_PROCESS, pid, nice)
    except OSError as e:   # not fatal: the run is only slower
        log(f"cannot renice pid {pid} to {nice}: {e}")


def _cpu_ns(pid: int | str) -> int | None:
    """CPU time a task has run so far (ns, /proc/<pid>/schedstat), None where unavailable."""
    try:
        return int(Path(f"/proc/{pid}/schedstat").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


# the trace: candump -L (log format), -d (a DROPCOUNT line when the kernel dropped frames for its
# socket), an 8 MiB receive buffer (-r); on the interface every data frame (filter 0:0) and every
# error frame (error mask #FFFFFFFF; candump's -e would print them human-readable, which -L refuses)
CANDUMP = ("candump", "-L", "-d", "-r", str(8 << 20))
CANDUMP_FILTER = ",0:0,#FFFFFFFF"

DRAIN_IDLE_S = 0.2      # candump has taken its backlog when it ran no CPU for this long
DRAIN_MAX_S = 30.0


def _drain(pid: int) -> float:
    """Let a (niced) candump empty its receive buffer before it is stopped: back to nice 0, then
    wait until it sits idle in recv. Returns the seconds waited (the trace check reports what a
    timeout would lose)."""
    _lockstep_nice(pid, 0)
    t0 = time.perf_counter()
    last = _cpu_ns(pid)
    while last is not None and time.perf_counter() - t0 < DRAIN_MAX_S:
        time.sleep(DRAIN_IDLE_S)
        now = _cpu_ns(pid)
        if now == last:
            break
        last = now
    return time.perf_counter() - t0


def default_vecu(params: str | Path) -> Path:
    """The virtual ECU `make hil-vecu PARAMS=<set>` builds for a stock set (its gains compiled
    in); a parameter file elsewhere has none by default (RigError: pass --vecu)."""
    if resolve_params(params).parent != PARAMS_DIR:
        raise RigError(f"--params {params!r} is a file, not a stock set ({', '.join(param_sets())}): "
                       f"the virtual ECU has its set's gains compiled in, so give the one built for "
                       f"this file with --vecu")
    return HIL_OUT / "bin" / Path(params).stem / "vecu"


def params_digest(p: Params) -> str:
    """What identifies a parameter set's values (not its name): the offline cache key, and the
    check that the analysis reads the file the drive ran with."""
    return hashlib.sha1(repr((p.vehicle, p.actuator, p.sensors, p.bypass)).encode()).hexdigest()[:12]


def scenario_inputs(params: str | Path, road: str, duration: float | None,
                    faults: FaultSpec) -> tuple[Params, Road, int, list[Fault]]:
    """(Params, Road, samples, faults) of a drive, every input checked before anything starts:
    ParamsError, RoadError, FaultError or RigError naming the bad value."""
    faults = parse_faults(faults)
    p = load_params(params)
    rd = roads.from_spec(road)
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise RigError(f"--duration {duration!r}: must be > 0 s (default: the road's "
                       f"{len(rd) * TICK_PERIOD_S:g} s)")
    n = len(rd) if duration is None else min(len(rd), int(round(duration / TICK_PERIOD_S)))
    if n < 1:
        raise RigError(f"--duration {duration!r}: shorter than one {TICK_PERIOD_S * 1e3:g} ms step")
    for f in faults:
        if f.start >= n * TICK_PERIOD_S:
            raise RigError(f"fault {f.kind} starts at {f.start:g} s, at or after the end of the "
                           f"{n * TICK_PERIOD_S:g} s drive: it would inject nothing")
    return p, rd, n, faults


_LIBC = ctypes.CDLL(None, use_errno=True)
_PR_SET_PDEATHSIG = 1      # linux/prctl.h


def _die_with(parent: int) -> Callable[[], None]:
    """preexec_fn: the child gets SIGTERM when the rig dies, however it dies (SIGKILL too), so no
    ECU, candump or babbler outlives it."""
    def f() -> None:
        _LIBC.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:     # the rig died before prctl took effect
            os._exit(1)
    return f


class Proc:
    """A child process with its stderr in a log file; stopped with SIGINT then SIGKILL, and
    SIGTERM-ed by the kernel if the rig dies first. pipe_to: argv of a sink that reads the child's
    stdout and writes `stdout` (it ends on the child's EOF, so it writes all it has read: it is
    not tied to the rig's life, it outlives the child by one write)."""

    def __init__(self, argv: Sequence[str | os.PathLike[str]], logfile: str | os.PathLike[str],
                 stdout: str | os.PathLike[str] | None = None,
                 pipe_to: Sequence[str] | None = None) -> None:
        self.argv = [str(a) for a in argv]
        self.logfile = Path(logfile)
        self._log = open(self.logfile, "ab")
        self._out = open(stdout, "wb") if stdout else None
        self.sink: subprocess.Popen[bytes] | None = None
        self.sink_argv = [str(a) for a in pipe_to or ()]
        if pipe_to:
            self.p = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=self._log,
                                      stdin=subprocess.DEVNULL, preexec_fn=_die_with(os.getpid()))
            self.sink = subprocess.Popen(self.sink_argv, stdin=self.p.stdout,
                                         stdout=self._out, stderr=self._log)
            if self.p.stdout is not None:       # always, with stdout=PIPE: the sink reads it
                self.p.stdout.close()
        else:
            self.p = subprocess.Popen(self.argv, stdout=self._out or self._log, stderr=self._log,
                                      stdin=subprocess.DEVNULL, preexec_fn=_die_with(os.getpid()))

    @property
    def children(self) -> list[dict]:
        """pid and program of the child (and of its sink)."""
        out = [dict(pid=self.p.pid, cmd=Path(self.argv[0]).name)]
        if self.sink is not None:
            out.append(dict(pid=self.sink.pid, cmd=Path(self.sink_argv[0]).name))
        return out

    def alive(self) -> bool:
        return self.p.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 5.0) -> int:
        if self.alive():
            self.p.send_signal(sig)
            try:
                self.p.wait(timeout)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        self.close()
        return self.p.returncode

    def kill(self) -> None:
        if self.alive():
            self.p.kill()
            self.p.wait()
        self.close()

    def close(self) -> None:
        if self.sink is not None and self.sink.poll() is None:
            try:        # the child is gone: the sink writes what it has and ends on EOF
                self.sink.wait(10.0)
            except subprocess.TimeoutExpired:
                self.sink.kill()
                self.sink.wait()
        for f in (self._log, self._out):
            if f and not f.closed:
                f.close()

    def wait_log(self, text: str, timeout: float = 20.0, count: int = 1) -> bool:
        """Wait until `text` occurs `count` times in the (shared, appended) log file."""
        t_end = time.time() + timeout
        while time.time() < t_end:
            if self.logfile.read_text(errors="replace").count(text) >= count:
                return True
            if not self.alive():
                return False
            time.sleep(0.02)
        return False


class Interrupted(RuntimeError):
    """The drive was stopped before its end (a signal, a participant that died): the run directory
    keeps what was recorded and its run.json says incomplete and why."""


WATCH_STEPS = 100           # the rig checks that candump and the ECU still run every this many steps
TRACE_BLOCK = 64 << 10      # in the microVM: the trace reaches the run directory in blocks this big
LAST_DRIVE = "last-drive"   # build/hil/last-drive: the newest complete bus run (make hil analyses it)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class RunStatus:
    """run.json in a run directory: state running | complete | incomplete (with the reason), and
    the pids of the rig and its children. A run directory whose state is not complete, or that
    has no run.json, is not a complete run: the analysis refuses it and latest never points at it."""

    def __init__(self, out: Path) -> None:
        self.path = Path(out) / "run.json"
        self.started = time.strftime("%Y-%m-%dT%H:%M:%S")

    def _write(self, state: str, procs: Sequence[Proc], **kw: str) -> None:
        d = dict(state=state, started=self.started, rig_pid=os.getpid(),
                 children=[c for pr in procs for c in pr.children], **kw)
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(d, indent=2) + "\n")
        os.replace(tmp, self.path)

    def running(self, procs: Sequence[Proc]) -> None:
        self._write("running", procs)

    def complete(self, procs: Sequence[Proc]) -> None:
        self._write("complete", procs, ended=time.strftime("%Y-%m-%dT%H:%M:%S"))

    def incomplete(self, reason: str, procs: Sequence[Proc]) -> None:
        self._write("incomplete", procs, reason=reason, ended=time.strftime("%Y-%m-%dT%H:%M:%S"))

    @staticmethod
    def survivors(out: Path) -> list[dict]:
        """The run's processes (rig and children, run.json) still alive: none once it is over."""
        state = RunStatus.read(out)
        procs = state.get("children", []) + ([dict(pid=state["rig_pid"], cmd="rig")] if "rig_pid" in state else [])
        return [pr for pr in procs if _alive(pr["pid"])]

    @staticmethod
    def read(out: Path) -> dict:
        """The run's state; a run directory from before run.json (trace and node.json written at
        the end only) counts as complete if it has its node.json."""
        f = Path(out) / "run.json"
        if f.exists():
            return json.loads(f.read_text())
        return dict(state="complete" if (Path(out) / "node.json").exists() else "incomplete",
                    reason="no run.json")


def _alive(pid: int) -> bool:
    """A process that exists and is not a zombie (/proc/<pid>/stat)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[-1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


class _Stopper:
    """SIGINT, SIGTERM, SIGHUP during a drive: the node ends the drive at its next step (the rig
    then stops the ECU and candump as at the end of any drive and keeps everything recorded);
    before the node runs, Interrupted is raised (the rig's finally stops what has started); while
    the rig is stopping and saving, a signal is only recorded. Handlers are restored after."""

    def __init__(self) -> None:
        self.node: PlantNode | None = None
        self.reason: str | None = None
        self._defer = False

    def stop(self, reason: str) -> None:
        self.reason = self.reason or reason
        if self.node is not None:
            self.node.stop(reason)

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        log(f"{name}: stopping the drive")
        self.stop(name)
        if self.node is None and not self._defer:
            raise Interrupted(name)

    @contextlib.contextmanager
    def signals(self) -> Iterator[None]:
        if threading.current_thread() is not threading.main_thread():
            yield       # signal handlers belong to the main thread; PDEATHSIG still covers children
            return
        # restored by deferred(), once the children are stopped and the run saved
        self._old = {sig: signal.signal(sig, self._on_signal) for sig in STOP_SIGNALS}
        yield

    @contextlib.contextmanager
    def deferred(self) -> Iterator[None]:
        self._defer = True
        self.node = None
        try:
            yield
        finally:
            for sig, h in getattr(self, "_old", {}).items():
                signal.signal(sig, h)


def _wait_socket(pid: int, timeout: float = 10.0) -> bool:
    """candump has opened its CAN socket (so no frame of the run can precede the trace)."""
    t_end = time.time() + timeout
    while time.time() < t_end:
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                if os.readlink(f"/proc/{pid}/fd/{fd}").startswith("socket:"):
                    time.sleep(0.2)   # bind follows socket() immediately
                    return True
        except OSError:
            pass
        time.sleep(0.02)
    return False


def check_interface(interface: str) -> None:
    """RigError unless the rig can run on `interface` (SocketCAN only)."""
    if interface != SOCKETCAN:
        raise RigError(f"interface {interface!r}: the rig's virtual ECU, candump and cangen run on "
                       f"SocketCAN only (--channel can0 with a USB adapter); to drive a real ECU on "
                       f"{interface} run the plant node: plant-sim node --interface {interface} ...")


def run(params: str | Path = "seed", road: str = DEFAULT_ROAD, duration: float | None = None,
        faults: FaultSpec = None, realtime: bool = False, mode: str = "tdc", iface: str = "vcan0",
        vecu: str | Path | None = None, name: str | None = None, sensor_seed: int | None = None,
        plots: bool = True, offline: bool = True, ecu_timeout: float = 2.0,
        out_root: str | Path = HIL_OUT, progress_s: float = 1.0, analysis: bool = True,
        interface: str = SOCKETCAN, latest: bool = True,
        auth_key: str | Path | None = SECOC_TEST_KEY) -> dict:
    """One HIL drive on SocketCAN channel `iface`; latest=False leaves build/hil/latest alone
    (benchmarks: `make hil-trace` keeps showing the user's drive). auth_key: the key file of the
    aggregated MAC for vecu and the node (None: no PLANT_Auth / ECU_Auth on the bus)."""
    check_interface(interface)
    mac_key = secoc.load_key(auth_key) if auth_key is not None else None

    t_run0 = time.perf_counter()
    sensor_seed = sim.SENSOR_SEED if sensor_seed is None else sensor_seed
    p, rd, n, faults = scenario_inputs(params, road, duration, faults)
    vecu = Path(vecu) if vecu else default_vecu(params)
    ensure_iface(iface)
    if not vecu.exists():
        raise RigError(f"virtual ECU {vecu} not built (make -f Makefile {vecu})")
    stamp = time.strftime("%Y%m%d-%H%M%S")
    name = name or f"{stamp}-{p.name}-{'rt' if realtime else 'lockstep'}-{mode}"
    out = Path(out_root) / name
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    log(f"run {out}: params {p.name}, road {road} ({n / 1000:.1f} s), "
        f"{'real-time' if realtime else 'lockstep'}, ECU loop {mode}, {len(faults)} fault(s), iface {iface}")

    status = RunStatus(out)
    stopper = _Stopper()
    procs = []
    trace_path = out / "trace.log"
    # In the microVM build/ is a 9p mount from the host (it survives the VM): candump writes into a
    # pipe and dd writes the trace into the run directory in TRACE_BLOCK blocks (a 9p write per
    # frame would be a round trip to qemu each); at most one block is in flight if the VM itself
    # dies, nothing if the rig or the drive is stopped. Natively candump writes the file itself.
    in_vm = bool(os.environ.get("HIL_IN_VM"))
    renice = in_vm and not realtime
    ecu_n = [0]
    ecu_box: dict[str, Proc] = {}    # "p": the ECU process, once started (kill_ecu replaces it)
    rig_events = []
    babblers = {}
    rig_faults = [f for f in faults if f.kind in RIG_FAULTS]
    kill_windows = [(int(round(f.start * 1000)), int(round(f.end * 1000))) for f in rig_faults
                    if f.kind == "kill_ecu"]

    def start_ecu() -> Proc:
        ecu_n[0] += 1
        stats = out / (f"ecu.json" if ecu_n[0] == 1 else f"ecu-{ecu_n[0]}.json")
        argv: list[str | os.PathLike[str]] = [vecu, "-i", iface, "--realtime" if realtime else "--lockstep",
                                              "--mode", mode, "--stats", stats]
        if auth_key is not None:
            argv += ["--auth-key", auth_key]
        e = Proc(argv, out / "ecu.log")
        procs.append(e)
        status.running(procs)
        if renice:
            _lockstep_nice(e.p.pid, LOCKSTEP_NICE["ecu"])
        if not e.wait_log("vecu: running", 20.0, count=ecu_n[0]):
            raise RigError(f"virtual ECU did not start; see {out / 'ecu.log'}")
        return e

    def on_step(k: int, t: float) -> None:
        for i, f in enumerate(rig_faults):
            ks, ke = int(round(f.start * 1000)), int(round(f.end * 1000))
            if k == ks:
                if f.kind in FLOOD_IDS:
                    fid = FLOOD_IDS[f.kind] or int(str(f.params.get("id", "050")), 16)
                    gap = f.params.get("gap_ms", 0.2)
                    babblers[i] = Proc(["cangen", iface, "-I", f"{fid:03X}", "-L", str(_dlc(fid)), "-D", "r",
                                        "-g", str(gap), "-i"], out / "babble.log")
                    log(f"t={t:.3f} s: babbling node starts flooding 0x{fid:03X} with random data "
                        f"every {gap} ms")
                elif f.kind == "kill_ecu":
                    ecu_box["p"].kill()
                    log(f"t={t:.3f} s: ECU process killed (SIGKILL)")
                rig_events.append(dict(t=t, k=k, event=f"{f.kind}_start"))
            if k == ke:
                if f.kind in FLOOD_IDS and i in babblers:
                    babblers.pop(i).stop()
                    log(f"t={t:.3f} s: babbling node stopped")
                elif f.kind == "kill_ecu":
                    ecu_box["p"] = start_ecu()
                    log(f"t={t:.3f} s: ECU process restarted")
                rig_events.append(dict(t=t, k=k, event=f"{f.kind}_end"))
        # a participant that died on its own ends the drive (incomplete): a dead candump loses
        # the trace, a dead ECU (outside a kill_ecu window) makes the rest of the drive meaningless
        if k % WATCH_STEPS == 0:
            if not cd.alive():
                stopper.stop(f"candump exited ({cd.p.returncode}) at t={t:.3f} s")
            elif not ecu_box["p"].alive() and not any(ks <= k <= ke for ks, ke in kill_windows):
                stopper.stop(f"the virtual ECU exited ({ecu_box['p'].p.returncode}) at t={t:.3f} s")

    cpu_ms, res, drain_s, ecu_rc, failure = {}, None, 0.0, None, None
    try:
        with stopper.signals():
            if in_vm:
                cd = Proc([*CANDUMP, iface + CANDUMP_FILTER], out / "candump.err", stdout=trace_path,
                          pipe_to=["dd", f"bs={TRACE_BLOCK}", "iflag=fullblock", "status=none"])
            else:
                cd = Proc([*CANDUMP, iface + CANDUMP_FILTER], out / "candump.err", stdout=trace_path)
            procs.append(cd)
            status.running(procs)
            if not _wait_socket(cd.p.pid):
                raise RigError("candump did not start")
            if renice:      # the trace writer with candump: woken per candump write, it batches
                for pid in [c["pid"] for c in cd.children]:
                    _lockstep_nice(pid, LOCKSTEP_NICE["candump"])
            ecu = ecu_box["p"] = start_ecu()
            node = PlantNode(p, rd, channel=iface, realtime=realtime, seed=sensor_seed, faults=faults,
                             ecu_timeout_s=ecu_timeout, progress_s=progress_s, auth_key=mac_key)
            cpu0 = {"node": _cpu_ns("self"), "ecu": _cpu_ns(ecu.p.pid), "candump": _cpu_ns(cd.p.pid)}
            stopper.node = node
            res = node.run(duration=n / 1000, on_step=on_step)
            stopper.node = None
            # CPU time per simulated step of each participant over the drive (+ the node's end
            # drain); not for the ECU if it was restarted (kill_ecu)
            cpu1 = {"node": _cpu_ns("self"), "ecu": _cpu_ns(ecu_box["p"].p.pid), "candump": _cpu_ns(cd.p.pid)}
            steps = max(int(res["counters"].get("samples", n)), 1)
            for key, ns0 in cpu0.items():
                ns1 = cpu1[key]
                if ns0 is None or ns1 is None or (key == "ecu" and ecu_box["p"] is not ecu):
                    continue
                cpu_ms[key] = (ns1 - ns0) / steps / 1e6
    except (Interrupted, KeyboardInterrupt) as e:
        stopper.stop(str(e) or "SIGINT")
    except BaseException as e:
        failure = e
        stopper.stop(f"the rig failed: {type(e).__name__}: {e}")
    finally:
        with stopper.deferred():        # stopping and saving are not interrupted again
            for b in babblers.values():
                b.stop()
            time.sleep(0.1)
            if "p" in ecu_box:
                ecu_rc = ecu_box["p"].stop(signal.SIGINT)
            if procs and procs[0].alive():
                drain_s = _drain(procs[0].p.pid)      # in the VM's lockstep candump lags by seconds
            for pr in procs:
                pr.stop(signal.SIGINT)
            if trace_path.exists():
                os.chmod(trace_path, trace_mod.FILE_MODE)   # a umask's 0600: readable by others
            reason = stopper.reason or (res or {}).get("counters", {}).get("stopped")
            if res is None:
                status.incomplete(reason or "the drive did not run", procs)
    if res is None:
        log(f"run {out} INCOMPLETE ({stopper.reason}); its partial trace: {trace_path}")
        if failure is not None:
            raise failure
        raise Interrupted(stopper.reason)
    wall = time.perf_counter() - t_run0
    rec = res["rec"]
    np.savez_compressed(out / "plant.npz", **rec)
    n_done = int(res["counters"].get("samples", n))    # a stopped or too slow run ends early
    scenario = dict(params=p.name, params_path=p.path, params_digest=params_digest(p),
                    road=road, n=n_done, faults=[f.to_dict() for f in faults],
                    realtime=realtime, mode=mode, iface=iface, vecu=str(vecu),
                    sensor_seed=sensor_seed, run_wall_s=wall, trace_drain_s=drain_s, ecu_exit=ecu_rc,
                    cpu_ms_per_step=cpu_ms,
                    auth_key=None if auth_key is None else str(auth_key),
                    in_vm=in_vm)
    (out / "node.json").write_text(json.dumps(dict(counters=res["counters"], events=res["events"],
                                                   rig_events=rig_events, faults=res["faults"],
                                                   plant_events=res.get("plant_events", {}),
                                                   sensor_clips=res.get("sensor_clips", {}),
                                                   scenario=scenario),
                                              indent=2, default=float))
    if reason:
        status.incomplete(reason, procs)
        log(f"run {out} INCOMPLETE ({reason}) after {n_done} of {n} steps; its partial trace: {trace_path}")
        raise Interrupted(reason)
    status.complete(procs)
    if not analysis:
        if latest:
            _link(out, Path(out_root) / LAST_DRIVE)
        log(f"bus run done in {wall:.1f} s (of it {drain_s:.1f} s waiting for candump to take its backlog); raw results in {out} (analysis: python -m plant_sim.hil.rig --analyse {out})")
        return {"out": str(out)}
    return analyse_dir(out, plots=plots, offline=offline, latest=latest)


def _link(out: str | os.PathLike[str], link: Path) -> None:
    """Point `link` at the run directory `out` (a sibling), replacing it atomically."""
    tmp = link.with_name(f".{link.name}.{os.getpid()}")
    try:
        if tmp.is_symlink() or tmp.exists():
            tmp.unlink()
        tmp.symlink_to(Path(out).name)
        os.replace(tmp, link)
    except OSError as e:
        log(f"cannot update {link}: {e}")


def analyse_dir(out: str | os.PathLike[str], plots: bool = True, offline: bool = True,
                latest: bool = True) -> dict:
    """Metrics, consistency, fault report and plots of a finished bus run (no bus needed); then,
    with latest, <its parent>/latest points at it. RigError for an incomplete run."""
    out = Path(out).resolve()
    state = RunStatus.read(out)
    if state["state"] != "complete":
        raise RigError(f"run {out} is incomplete ({state.get('reason') or state['state']}): nothing "
                       f"to analyse; its partial trace is {out / 'trace.log'}")
    nj = json.loads((out / "node.json").read_text())
    sc = nj["scenario"]
    p = load_params(sc.get("params_path", sc["params"]))    # the file the drive ran with
    if sc.get("params_digest", params_digest(p)) != params_digest(p):
        raise RigError(f"{p.path} changed since the drive in {out} (digest {params_digest(p)}, the "
                       f"drive's {sc['params_digest']}): its analysis would compare another car")
    rd = roads.from_spec(sc["road"])
    n = int(sc["n"])
    rec = dict(np.load(out / "plant.npz"))
    rec["plant_events"] = nj.get("plant_events", {})
    rec["sensor_clips"] = nj.get("sensor_clips", {})
    res = dict(rec=rec, counters=nj["counters"], events=nj["events"])
    faults = parse_faults(sc["faults"])
    tr = trace_mod.read(out / "trace.log")
    os.chmod(out / "trace.log", trace_mod.FILE_MODE)
    exported = trace_mod.export(tr, out)     # trace.asc, trace.blf, trace_sim.log (simulated clock)
    log(f"trace: {len(tr.frames)} frames; wrote " + ", ".join(exported))
    report = analyse(out, p, rd, n, rec, res, faults, sc["realtime"], sc["mode"], offline=offline, tr=tr)
    report["hil"]["timing"]["run_wall_s"] = sc["run_wall_s"]
    report["hil"]["timing"]["in_vm"] = sc.get("in_vm", False)
    report["hil"]["ecu_exit"] = sc["ecu_exit"]
    (out / "metrics.json").write_text(json.dumps(report, indent=2, default=_json_default) + "\n")
    if plots:
        try:
            make_plots(out, p, rec, report)
        except Exception as e:  # noqa: BLE001 - a plot failure must not hide the run
            log(f"plots failed: {e}")
    print_summary(out, report)
    if latest:
        _link(out, out.parent / "latest")
    return report


def _json_default(o: object) -> object:
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def hil_result(p: Params, rec: dict[str, Any], cfg_limit: float) -> dict[str, Any]:
    """The node's record in plant_sim.sim.closed_loop's shape (so sim.run_metrics applies)."""
    v_max = float(p.actuator.v_max)
    r = rec["r"]
    u = rec["u"]
    r_sat = np.abs(r) >= cfg_limit - 0.5
    v_sat = np.abs(u) >= v_max - 5e-4
    p_sat = rec["saturated"] > 0
    n = len(r)
    return dict(run="tdc", t=np.arange(n + 1) * 1e-3, x=rec["x"], F=rec["F"], accel=rec["accel"],
                strut_meas=rec["strut_meas"], F_meas=rec["F_meas"], r=r, u=u, sat=r_sat | v_sat | p_sat,
                r_sat=r_sat, v_sat=v_sat, p_sat=p_sat, events=rec.get("plant_events", {}),
                sensor_clips=rec.get("sensor_clips", {}), config=None,
                strut_active=np.asarray(rec["strut"]) != 0, bypass_opening=rec["bypass_opening"])


def ecu_stats(out: Path) -> list:
    st = []
    for f in sorted(out.glob("ecu*.json")):
        try:
            st.append(json.loads(f.read_text()))
        except (OSError, ValueError):
            st.append({"file": f.name, "error": "unreadable (ECU killed before writing it)"})
    return st


def consistency(tr: Trace, counters: dict[str, Any], ecus: Sequence[dict[str, Any]],
                killed: bool = False) -> dict:
    """No frame may be lost without the trace recording it: the trace's per-ID counts must equal
    what the senders sent and the receivers got, and no socket (candump, ECU) dropped frames."""
    cnt = tr.count()
    c = counters
    ecu_tx = sum(e.get("tx_frames", 0) for e in ecus)
    ecu_status = sum(e.get("tx_status", 0) for e in ecus)
    ecu_auth = sum(e.get("auth_sent", 0) for e in ecus)
    ecu_txerr = sum(e.get("tx_errors", 0) for e in ecus)
    ecu_ovfl = sum(e.get("rxq_ovfl_drops", 0) for e in ecus)
    checks = {
        "chassis_sent_eq_trace": (c["sent_chs"], cnt.get(ID_CHS, 0)),
        "actuator_sent_eq_trace": (c["sent_act"], cnt.get(ID_ACT, 0)),
        "ticks_sent_eq_trace": (c["sent_tick"], cnt.get(ID_TICK, 0)),
        "ecu_cmd_sent_eq_trace": (ecu_tx - ecu_status - ecu_auth, cnt.get(ID_CMD, 0)),
        "ecu_auth_sent_eq_trace": (ecu_auth, cnt.get(ID_ECU_AUTH, 0)),
        "plant_auth_sent_eq_trace": (c.get("sent_auth", 0), cnt.get(ID_PLANT_AUTH, 0)),
        "ecu_status_sent_eq_trace": (ecu_status, cnt.get(ID_STATUS, 0)),
        # every frame the node received, accepted or not (runs recorded before the node counted
        # them per ID: accepted + failed E2E)
        "plant_cmd_received_eq_trace": (c.get("rx_frames_ECU_ValveCmd", c["rx_cmd"] + c["rx_cmd_bad"]),
                                        cnt.get(ID_CMD, 0)),
        "plant_status_received_eq_trace": (c.get("rx_frames_ECU_Status", c["rx_status"] + c["rx_status_bad"]),
                                           cnt.get(ID_STATUS, 0)),
        "plant_ecu_auth_received_eq_trace": (c.get("rx_frames_ECU_Auth", 0), cnt.get(ID_ECU_AUTH, 0)),
    }
    out = {k: dict(sent_or_received=a, trace=b, ok=bool(a == b)) for k, (a, b) in checks.items()}
    if killed:
        # a SIGKILLed ECU writes no counters: what it sent is known only from the trace, and the
        # plant's received counts (checked above) must still equal the trace
        for k in ("ecu_cmd_sent_eq_trace", "ecu_status_sent_eq_trace", "ecu_auth_sent_eq_trace"):
            out[k]["ok"] = True
            out[k]["note"] = "n/a: an ECU instance was SIGKILLed (no counters); surviving instances only"
    out["candump_drop_lines"] = dict(value=len(tr.drop_lines), ok=not tr.drop_lines)
    # any other line candump wrote that is not a frame: the record is not the bus either
    other = len(tr.other_lines) - len(tr.drop_lines)
    out["trace_lines_not_frames"] = dict(value=other, ok=other == 0)
    # the DBC's bus is classic CAN: an FD frame is not the rig's; error frames (candump -e) are
    # recorded, not a loss: reported here, and the ECU's own error state is in its status
    out["trace_fd_frames"] = dict(value=tr.fd_frames, ok=tr.fd_frames == 0)
    out["trace_error_frames"] = dict(value=tr.error_frames, ok=True)
    out["ecu_socket_overflow_drops"] = dict(value=ecu_ovfl, ok=ecu_ovfl == 0)
    out["ecu_tx_errors"] = dict(value=ecu_txerr, ok=ecu_txerr == 0)
    out["node_tx_errors"] = dict(value=c["tx_errors"], ok=c["tx_errors"] == 0)
    # the node's receive queue overflowed (SocketCAN's SO_RXQ_OVFL count), and frames of a second
    # sender of an ECU or node ID (plant_sim.hil.node): the bus was not the rig's alone
    out["node_rx_lost"] = dict(value=c.get("rx_lost"), ok=not c.get("rx_lost"))
    second = sum(c.get("second_sender_frames", {}).values())
    out["second_senders"] = dict(value=second, per_id=c.get("second_sender_frames", {}), ok=second == 0)
    return {**out, "all_ok": all(v["ok"] for v in out.values())}


def genuine_ticks(tr: Trace, faults: Sequence[Fault]) -> tuple[Trace, int, list[int]]:
    """(tr with only the plant node's RIG_Tick frames, each carrying its step k, the number of
    them, the step of each forged one in trace order). The node sends index k at step k, or k - ks
    after a tick_restart at ks (plant_sim.hil.node); any other RIG_Tick is forged (tick_flood),
    so it does not move the simulated clock the report reads and a restarted index counts on.
    Only for a drive with a tick_flood or tick_restart (elsewhere the trace as recorded)."""
    if not any(f.kind in ("tick_flood", "tick_restart") for f in faults):
        return tr, sum(1 for f in tr.frames if f.id == ID_TICK and not f.ext and not f.rtr), []
    codec = Codec()
    restarts = sorted(int(round(f.start * 1000)) for f in faults if f.kind == "tick_restart")
    frames, k, forged = [], 0, []
    for f in tr.frames:
        if f.id == ID_TICK and not f.ext and not f.rtr:
            ks = max((s for s in restarts if s <= k), default=0)
            if codec.frame_ok(ID_TICK, f.data) and \
                    int(codec.decode_frame(ID_TICK, f.data)["TICK_Index"]) == (k - ks) & 0xFFFF:
                frames.append(dataclasses.replace(f, data=codec.encode_frame("RIG_Tick", {"TICK_Index": k & 0xFFFF})[1]))
                k += 1
            else:
                forged.append(k - 1)
            continue
        frames.append(f)
    return dataclasses.replace(tr, frames=frames), k, forged


def ecu_caught_up(gen: Trace, start: int, horizon: int = FLOOD_TAIL_STEPS) -> int:
    """The first step from `start` on after which the ECU answers one RIG_Tick per step again (gen:
    genuine_ticks' trace). During a tick flood it also answers forged ticks (vecu: one command per
    drain of queued ticks): commands beyond one per genuine tick, and for the ECU the flood ends
    where those stop. A second command in a step after one without is not such a command but the
    ECU's late answer to the tick before, whose wait ended first (the node waits 3 ms while it
    counts the ECU silent, as in a flood's conflict hold: too short on a slow guest, official CI
    2026-12-18, where a step counted so put the end 24 ms after the flood)."""
    codec = Codec()
    per = Counter(int(k) for f, k in zip(gen.frames, sim_step_tags(gen))
                  if f.id == ID_CMD and start <= k < start + horizon and codec.frame_ok(f.id, f.data))
    owed, last = 0, start - 1          # owed: genuine ticks before this one not answered yet
    for k in range(start, start + horizon):
        n = per.get(k, 0)
        answered = min(n, 1 + owed)
        if n > answered:               # more commands than genuine ticks so far
            last = k
        owed += 1 - answered
    return last + 1


def first_bad_command(gen: Trace) -> int | None:
    """The step of the first ECU_ValveCmd that fails E2E (one the ECU did not send), or None."""
    codec = Codec()
    return next((int(k) for f, k in zip(gen.frames, sim_step_tags(gen))
                 if f.id == ID_CMD and not codec.frame_ok(f.id, f.data)), None)


def judged_windows(gen: Trace, faults: Sequence[Fault], forged: Sequence[int]) -> list[Fault]:
    """The fault windows as the ECU met them (gen, forged: genuine_ticks'): a cangen flood starts
    with its first forged frame on the bus (cangen's start-up takes several simulated ms after the
    rig launches it); a tick flood ends at the first genuine tick after its last forged one (a
    frame cangen sent before the rig stopped it can come after the window's end) or where the ECU
    answers one tick per step again, whichever is later."""
    onset = {"tick_flood": forged[0] if forged else None, "cmd_flood": first_bad_command(gen)}
    out = []
    for f in faults:
        k0 = onset.get(f.kind)
        if k0 is not None:
            f = dataclasses.replace(f, start=k0 / 1000)
        if f.kind == "tick_flood":
            ke = int(round(f.end * 1000))
            last = max((k for k in forged if k < ke + FLOOD_TAIL_STEPS), default=ke - 1)
            f = dataclasses.replace(f, end=max(ke, last + 1, ecu_caught_up(gen, ke)) / 1000)
        out.append(f)
    return out


def fault_report(tr: Trace, faults: Sequence[Fault], rec: dict[str, np.ndarray],
                 node_events: Sequence[dict[str, Any]], p: Params | None = None) -> list:
    """Per fault window, from the trace (lockstep: simulated step = newest genuine RIG_Tick's step,
    genuine_ticks: forged ticks are left out and counted, forged_ticks; the windows judged_windows'):
    detect_ms  first ECU_Status at/after the start reporting the expected flag(s)
    left_active_ms  first ECU_Status at/after the start with ST_State != ACTIVE
    zero_v_ms  first ECU_ValveCmd at/after the start from which CMD_Voltage stays 0 for 5 steps
               (kill_ecu: the plant's applied voltage, the ECU being dead)
    passive_ms first ECU_ValveCmd at/after the start with CMD_StrutActive = 0 (bypass open;
               kill_ecu: the bypass command the plant applied)
    strut_closed_in_safe_state  ECU_ValveCmd frames with CMD_StrutActive = 1 from passive_ms to
               5 steps past zero_v_ms (must be 0: the strut stays passive while the valve ramps)
    recover_ms first ECU_Status at/after the end with ST_State == ACTIVE (counted from the end).
    sens_mon   strut_* faults: ST_SensMon (its DBC name) of the first ECU_Status at/after the start
               that reports a verdict; it must be the fault's (strut_faults.expected_reason), and
               the flag the one of the channel's side (strut_faults.CHANNEL_FLAG).
    The strut check is in frame order (a tick flood makes several commands share a step).
    Frames are decoded with the DBC's codec (E2E-checked; a frame that fails is not used)."""
    codec = Codec()
    gen, _, forged_steps = genuine_ticks(tr, faults)
    forged = len(forged_steps)
    faults = judged_windows(gen, faults, forged_steps)
    tr = gen
    tags = sim_step_tags(tr)
    st_kl: list[int] = []
    st_state_l: list[int] = []
    st_flags_l: list[int] = []
    st_mon_l: list[int] = []
    cmd_kl: list[int] = []
    cmd_v_l: list[int] = []
    cmd_strut_l: list[int] = []
    for fr, k in zip(tr.frames, tags):
        if fr.id not in (ID_STATUS, ID_CMD) or fr.ext or fr.rtr or not codec.frame_ok(fr.id, fr.data):
            continue
        d = codec.decode_frame(fr.id, fr.data)
        if fr.id == ID_STATUS:
            st_kl.append(k)
            st_state_l.append(int(d["ST_State"]))
            st_flags_l.append(fault_word(d))
            st_mon_l.append(int(d["ST_SensMon"]))
        else:
            cmd_kl.append(k)
            cmd_v_l.append(int(round(float(d["CMD_Voltage"]) * 1000.0)))    # mV
            cmd_strut_l.append(int(d["CMD_StrutActive"]))
    # integer arrays even when empty (a trace without an ECU_Status or command: flags are masked)
    st_k, st_state, st_flags, st_mon = (np.array(x, dtype=np.int64) for x in (st_kl, st_state_l, st_flags_l, st_mon_l))
    cmd_k, cmd_v, cmd_strut = (np.array(x, dtype=np.int64) for x in (cmd_kl, cmd_v_l, cmd_strut_l))
    reps = []
    for f in faults:
        ks, ke = int(round(f.start * 1000)), int(round(f.end * 1000))
        exp = dict(EXPECT.get(f.kind, dict(flags=0, zero_v=False)))
        want = exp["flags"]
        if f.kind == "sensor":
            want = {"chassis": FLAG["CHS_SENSOR"], "actuator": FLAG["ACT_SENSOR"]}.get(
                f.target, FLAG["CHS_SENSOR"] | FLAG["ACT_SENSOR"])
        elif EXPECT.get(f.kind) is _E2E_SHARE:      # the row's own E2E flag
            want = {"chassis": FLAG["CHS_E2E"], "actuator": FLAG["ACT_E2E"]}.get(f.target, want)
        elif f.kind in strut_faults.STRUT_FAULT_KINDS:  # the flag of the channel's side
            want = FLAG[strut_faults.CHANNEL_FLAG[str(f.params["channel"])]]
        r: dict[str, Any] = dict(kind=f.kind, target=f.target, start_ms=ks, end_ms=ke, expected_flags=want,
                                 expect_zero_v=exp["zero_v"], forged_ticks=forged)
        after = st_k >= ks
        if want:
            hit = after & ((st_flags & want) != 0)
            r["detect_ms"] = int(st_k[hit][0] - ks) if hit.any() else None
            r["flags_seen"] = int(np.bitwise_or.reduce(st_flags[(st_k >= ks) & (st_k <= ke + 60)])) \
                if ((st_k >= ks) & (st_k <= ke + 60)).any() else 0
        if f.kind in strut_faults.STRUT_FAULT_KINDS:
            mon = after & (st_mon != 0)
            r["sens_mon"] = strut_faults.SENS_MON.get(int(st_mon[mon][0])) if mon.any() else None
            r["expected_sens_mon"] = strut_faults.expected_reason(f.kind, f.params, p)
        la = after & (st_state != 1) & (st_k < ke + 60)
        r["left_active_ms"] = int(st_k[la][0] - ks) if la.any() else None
        if f.kind == "kill_ecu":
            u = rec["u"]
            z = np.nonzero(np.abs(u[ks:ke]) == 0)[0]
            r["zero_v_ms"] = int(z[0]) if z.size else None
            r["plant_silent_steps"] = int((rec["ecu_alive"][ks:ke] == 0).sum())
            strut = rec.get("strut")
            pz = np.nonzero(strut[ks:ke] == 0)[0] if strut is not None else np.zeros(0, int)
            r["passive_ms"] = int(pz[0]) if pz.size else None
            if strut is not None and pz.size:   # while the ECU is dead the plant must keep the bypass open
                silent = rec["ecu_alive"][ks:ke] == 0
                r["strut_closed_in_safe_state"] = int((strut[ks:ke][silent] != 0).sum())
        else:
            zk, jz = None, 0
            sel = np.nonzero((cmd_k >= ks) & (cmd_k < ke + 60))[0]
            for j in sel:
                w = cmd_v[j:j + 5]
                if w.size == 5 and not np.any(w):
                    zk, jz = int(cmd_k[j] - ks), int(j)
                    break
            r["zero_v_ms"] = zk
            pz = sel[cmd_strut[sel] == 0]
            r["passive_ms"] = int(cmd_k[pz[0]] - ks) if pz.size else None
            if pz.size and zk is not None:
                r["strut_closed_in_safe_state"] = int((cmd_strut[pz[0]:jz + 6] != 0).sum())
        rec_sel = (st_k >= ke) & (st_state == 1)
        r["recover_ms"] = int(st_k[rec_sel][0] - ke) if rec_sel.any() else None
        # verdict
        ok = True
        bound_detect = exp.get("detect_ms", BOUND_DETECT_MS)
        if want:
            ok &= r.get("detect_ms") is not None and r["detect_ms"] <= bound_detect
        bound_zero_v = exp.get("zero_v_ms", BOUND_ZERO_V_MS)
        bound_passive = exp.get("passive_ms", BOUND_PASSIVE_MS)
        bound_recover = exp.get("recover_ms", BOUND_RECOVER_MS if f.kind != "kill_ecu" else BOUND_RECOVER_MS + 60)
        if exp["zero_v"]:
            ok &= r["zero_v_ms"] is not None and r["zero_v_ms"] <= bound_zero_v
            # ... and the strut on its passive path: bypass open within its bound, not closed
            # again while the valve ramps (the trace's CMD_StrutActive; kill_ecu: the plant's own)
            ok &= r["passive_ms"] is not None and r["passive_ms"] <= bound_passive
            ok &= r.get("strut_closed_in_safe_state") == 0
        elif exp.get("degrades"):
            ok &= r["left_active_ms"] is not None
            ok &= r["passive_ms"] is not None and r["passive_ms"] <= bound_passive
        else:
            ok &= r["left_active_ms"] is None      # tolerated faults must not degrade the ECU
        if not exp.get("latched"):
            ok &= r["recover_ms"] is not None and r["recover_ms"] <= bound_recover
        if "expected_sens_mon" in r:
            ok &= r["sens_mon"] == r["expected_sens_mon"]
        r["bounds_ms"] = dict(detect=bound_detect, zero_v=bound_zero_v, passive=bound_passive,
                              recover=bound_recover)
        r["ok"] = bool(ok)
        reps.append(r)
    return reps


def safe_state_ride(p: Params, rd: Road, rec: dict[str, Any], frep: dict) -> dict | None:
    """The ride during one fault's safe state against the passive car. Window: from the fault's
    zero_v step (valve held at 0 V, CMD_StrutActive = 0) to its end, at least SAFE_RIDE_MIN_MS.
    Passive: plant_sim.sim.closed_loop's passive run (the same vehicle without an actuator force)
    over the same road window, started from the HIL car's true state at the window's first
    sample, so both see the same road from the same state. Ratios HIL / passive - 1."""
    if frep.get("zero_v_ms") is None:
        return None
    k0 = int(frep["start_ms"]) + int(frep["zero_v_ms"])
    k1 = min(int(frep["end_ms"]), len(rec["accel"]))
    if k1 - k0 < SAFE_RIDE_MIN_MS:
        return None
    seg = Road(t=rd.t[k0:k1] - rd.t[k0], zr=rd.zr[k0:k1], zr_dot=rd.zr_dot[k0:k1], spec=f"window {k0}-{k1} ms")
    pas = sim.closed_loop(p, seg, "passive", None, x0=rec["x"][k0])
    hil = mt.ride(rec["accel"][k0:k1], rec["x"][k0 + 1:k1 + 1, 0], rec["x"][k0 + 1:k1 + 1, 2])
    ref = mt.ride(pas["accel"], pas["x"][1:, 0], pas["x"][1:, 2])
    rel = {k: hil[k] / ref[k] - 1.0 for k in ("rms_sprung_accel", "rms_tire_deflection", "rms_susp_travel")}
    byp = rec.get("bypass_opening")
    ok = all(abs(rel[k]) <= SAFE_RIDE_TOL for k in ("rms_sprung_accel", "rms_tire_deflection"))
    return dict(window_ms=[k0, k1], hil=hil, passive=ref, relative_to_passive=rel,
                bypass_opening_min=float(np.min(byp[k0:k1])) if byp is not None else None,
                valve_max_abs_V=float(np.max(np.abs(rec["u"][k0:k1]))), tolerance=SAFE_RIDE_TOL, ok=bool(ok))


def analyse(out: Path, p: Params, rd: Road, n: int, rec: dict[str, Any], res: dict[str, Any],
            faults: Sequence[Fault], realtime: bool, mode: str, offline: bool = True,
            tr: Trace | None = None) -> dict:
    cfg = design.controller_config(p, mode=mode)
    hres = hil_result(p, rec, float(cfg["force_limit_N"]))
    runs = {"hil": sim.run_metrics(p, hres)}
    road_n = rd if n == len(rd) else _cut_road(rd, n)
    if offline:
        off_metrics, off = offline_reference(p, road_n, mode, cfg)
        runs.update(off_metrics)
        np.savez_compressed(out / "offline.npz", **off)
    tr = trace_mod.read(out / "trace.log") if tr is None else tr
    ecus = ecu_stats(out)
    c = res["counters"]
    bus = trace_mod.bus_load(tr)
    lat = trace_mod.latency(tr)
    per = trace_mod.cmd_period_stats(tr)
    timing = dict(sim_s=c["sim_s"], node_wall_s=c["wall_s"], speed_vs_real_time=c["speed_vs_real_time"],
                  wall_per_sim_s=c["wall_s"] / c["sim_s"] if c["sim_s"] else math.nan,
                  in_vm=bool(os.environ.get("HIL_IN_VM")))
    for k in ("lockstep_rtt_us_p50", "lockstep_rtt_us_p99", "lockstep_rtt_us_max"):
        if k in c:
            timing[k] = c[k]
    timing.update(lat)
    timing.update(per)
    if realtime:
        timing["ecu_missed_deadlines"] = sum(e.get("missed_deadlines", 0) for e in ecus)
        timing["ecu_max_late_us"] = max([e.get("max_late_us", 0) for e in ecus] or [0])
        timing["plant_overruns"] = c.get("overruns", 0)
    pas = runs.get("passive")
    rel = {}
    if pas:
        for run, m in runs.items():
            if run != "passive":
                rel[run] = {k: m[k] / pas[k] - 1.0 for k in
                            ("rms_sprung_accel", "rms_susp_travel", "rms_tire_deflection")}
    retained = {}
    if "lqr_ideal_offline" in rel and -rel["lqr_ideal_offline"]["rms_sprung_accel"] > 0:
        # share of the ideal-force LQR's RMS sprung-acceleration reduction each run keeps
        # (plant_sim.sim.summary's accel_reduction_retained, same road and sensor seed)
        red = -rel["lqr_ideal_offline"]["rms_sprung_accel"]
        retained = {run: -r["rms_sprung_accel"] / red for run, r in rel.items()}
    comparison = {}
    if offline and f"{mode}_offline" in runs:
        off = np.load(out / "offline.npz")
        a_h, a_o = rec["accel"], off["accel"]
        comparison = dict(
            accel_rms_rel_diff=runs["hil"]["rms_sprung_accel"] / runs[f"{mode}_offline"]["rms_sprung_accel"] - 1,
            travel_rms_rel_diff=runs["hil"]["rms_susp_travel"] / runs[f"{mode}_offline"]["rms_susp_travel"] - 1,
            tyre_rms_rel_diff=runs["hil"]["rms_tire_deflection"] / runs[f"{mode}_offline"]["rms_tire_deflection"] - 1,
            accel_error_rms_rel=float(np.sqrt(np.mean((a_h - a_o) ** 2)) / np.sqrt(np.mean(a_o ** 2))),
            force_error_rms_rel=float(np.sqrt(np.mean((rec["F"] - off["F"]) ** 2)) / np.sqrt(np.mean(off["F"] ** 2))),
            voltage_error_rms_V=float(np.sqrt(np.mean((rec["u"] - off["u"]) ** 2))),
        )
        # Force tracking from the ECU's first ACTIVE step on (before it, the ECU is in INIT for its
        # 20 ms qualification at 0 V with r = 0, while the offline golden model controls at once).
        nz = np.nonzero(rec["r"])[0]
        k0 = int(nz[0]) if nz.size else 0
        comparison["first_active_step"] = k0
        for name, d in (("hil", rec), ("offline", off)):
            vrel = d["x"][:, 1] - d["x"][:, 3]
            # over the periods the force loop ran (the ride scheduler's passive ones track nothing)
            active = np.asarray(d["strut"])[k0:] != 0 if "strut" in d else None
            ft = mt.force_tracking(p.actuator, d["r"][k0:], d["F"][k0:], vrel[k0:], active=active)
            comparison[f"force_error_rel_from_active_{name}"] = ft["rms_force_error_rel"]
            comparison[f"force_error_reachable_rel_from_active_{name}"] = ft["rms_force_error_reachable_rel"]
            # issue 4 asks for the error against the undelayed, unclipped reference beside it:
            # rms(F(k) - r(k)) and rms(F(k+1) - r(k)), relative to the unclipped reference's RMS
            rr = mt.rms(d["r"][k0:])
            tracking: dict[str, float | None] = dict(ft)
            tracking["rms_force_error_undelayed_rel"] = ft["rms_force_error_undelayed"] / rr if rr > 0 else None
            tracking["rms_force_error_unclipped_rel"] = ft["rms_force_error_unclipped"] / rr if rr > 0 else None
            tracking["rms_force_ref"] = rr
            comparison[f"force_tracking_from_active_{name}"] = tracking
        comparison["silent_steps"] = res["counters"].get("silent_steps", 0)
    freps = fault_report(tr, faults, rec, res["events"], p) if faults else []
    for fr in freps:
        if fr["expect_zero_v"]:
            fr["safe_state_ride"] = safe_state_ride(p, rd, rec, fr)
    report = {
        "params": p.name, "road": sim.road_info(road_n), "mode": "realtime" if realtime else "lockstep",
        "loop_mode": mode, "scorecard": scorecard_of(p.name, runs, mode, road_n.spec),
        "runs": runs, "relative_to_passive": rel, "accel_reduction_retained": retained,
        "controller": {k: cfg[k] for k in getattr(design, "CONFIG_KEYS", ()) if k in cfg},
        "design": cfg.get("design"), "rho": cfg.get("rho"),
        "hil": dict(timing=timing, bus=bus, ecu=ecus, node=c, events=res["events"],
                    consistency=consistency(tr, c, ecus, killed=any(f.kind == "kill_ecu" for f in faults)),
                    faults=freps,
                    offline_comparison=comparison,
                    trace=dict(frames=len(tr.frames), per_id={f"0x{k:03X}": v for k, v in sorted(tr.count().items())},
                               drop_lines=len(tr.drop_lines), error_frames=tr.error_frames,
                               fd_frames=tr.fd_frames)),
    }
    return report


def scorecard_of(pset: str, runs: dict[str, Any], mode: str, road: str | None) -> dict[str, Any]:
    """The ride-first scorecard (plant_sim.sim.scorecard) of a HIL run: the bus run is the shipped
    controller when the ECU ran its TDC mode (else it is judged as an alternative controller), the
    offline runs keep their roles (passive reference, ideal LQR, the same law offline). road: the
    drive's road spec, as `make sim` gives it, so the "passive" verdict applies the same way."""
    t = scorecard.default_targets()
    names = {"hil": t.shipped if mode == t.shipped else f"hil_{mode}", "passive": t.reference,
             "lqr_ideal_offline": t.ideal[0]}
    mets = {names.get(run, run): m for run, m in runs.items()}
    return scorecard.compact(scorecard.scorecard(pset, mets, t, road=road))


def offline_reference(p: Params, road: Road, mode: str, cfg: dict[str, Any],
                      sensor_seed: int | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Offline closed loop of `make sim` (plant_sim.sim.closed_loop, same road, same sensor seed)
    for `mode` and passive. The `mode` run is the ECU's path (closed_loop's ECU_PATH run: the
    strut's readings, the bit-exact estimate, the golden law in `mode`), what the virtual ECU
    runs. Cached in build/hil/offline-cache, so `make test-hil` computes it on the host (native
    speed) before the microVM starts, and the guest only reads it."""
    sensor_seed = sim.SENSOR_SEED if sensor_seed is None else sensor_seed
    h = hashlib.sha1(json.dumps({k: cfg[k] for k in sorted(cfg) if k != "design"}, sort_keys=True,
                                default=str).encode()).hexdigest()[:10]
    key = (f"{p.name}-{params_digest(p)}-{road.spec or 'road'}-{len(road)}-{mode}-{sim.ECU_PATH}-{sensor_seed}-{h}"
           .replace(":", "_").replace("/", "_"))
    cache = HIL_OUT / "offline-cache"
    fj, fz = cache / f"{key}.json", cache / f"{key}.npz"
    if fj.exists() and fz.exists():
        cached = json.loads(fj.read_text())
        if "lqr_ideal_offline" in cached:        # older cache entries lack the ideal-force LQR run
            return cached, dict(np.load(fz))
    mets = {}
    keep = {}
    # lqr_ideal: the ideal-force LQR on the same road and sensor seed, the reference of issue 4's
    # "Ride" target (share of its RMS sprung-acceleration reduction the HIL loop keeps)
    for run in ("passive", mode, "lqr_ideal"):
        res = sim.closed_loop(p, road, sim.ECU_PATH if run == mode else run,
                              None if run == "passive" else dict(cfg, mode=mode), sensor_seed=sensor_seed)
        name = "passive" if run == "passive" else f"{run}_offline"
        mets[name] = sim.run_metrics(p, res)
        if run == mode:
            keep = dict(x=res["x"], F=res["F"], accel=res["accel"], r=res["r"], u=res["u"],
                        strut=res["strut_active"].astype(np.int8))
    cache.mkdir(parents=True, exist_ok=True)
    fj.write_text(json.dumps(mets, default=_json_default))
    np.savez_compressed(fz, **keep)
    return mets, keep


def _cut_road(rd: Road, n: int) -> Road:
    return Road(t=rd.t[:n], zr=rd.zr[:n], zr_dot=rd.zr_dot[:n], spec=rd.spec)


# The zoomed time traces: a window short enough to see single periods (10 s in one figure turns
# the force and valve panels into solid blocks): from the first fault's start (minus a lead-in)
# or, without faults, from ZOOM_START_S.
ZOOM_WIDTH_S = 0.25
ZOOM_START_S = 2.0
ZOOM_LEAD_S = 0.05


def zoom_window(n: int, faults: list) -> tuple[float, float]:
    """(start, end) in s of the zoomed time traces of an n-step run."""
    t_end = n * 1e-3
    start = faults[0]["start_ms"] / 1000 - ZOOM_LEAD_S if faults else ZOOM_START_S
    start = min(max(start, 0.0), max(t_end - ZOOM_WIDTH_S, 0.0))
    return start, min(start + ZOOM_WIDTH_S, t_end)


def _time_traces(plt: Any, t: np.ndarray, rec: dict[str, Any], off: Any, report: dict[str, Any],
                 window: tuple[float, float] | None = None) -> tuple[Any, Any]:
    """Acceleration, force, valve voltage and ECU state of a run (over `window`, (t0, t1) in s)."""
    sel = slice(None) if window is None else slice(int(round(window[0] * 1000)), int(round(window[1] * 1000)))
    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    lw = 0.7 if window is None else 1.2
    ax[0].plot(t[sel], rec["accel"][sel], "C2", lw=lw, label="HIL (firmware over vcan)")
    if off is not None:
        ax[0].plot(t[sel], off["accel"][sel], "k--", lw=0.6, label="offline golden model")
    ax[0].set_ylabel("sprung accel (m/s²)")
    ax[1].step(t[sel], rec["r"][sel], "C0", where="post", lw=lw, label="CMD_ForceRef r(k)")
    ax[1].plot(t[sel] + 1e-3, rec["F"][1:][sel], "C3", lw=lw, label="actuator force F(k+1)")
    ax[1].set_ylabel("force (N)")
    ax[2].step(t[sel], rec["u"][sel], "C1", where="post", lw=lw, label="valve voltage applied (held for the period)")
    ax[2].set_ylabel("valve (V)")
    ax[3].step(t[sel], rec["st_state"][sel], "C4", where="post", label="ECU ST_State (0 INIT 1 ACTIVE 2 DEGR 3 FAILSAFE)")
    ax[3].step(t[sel], 1 - rec["ecu_alive"][sel], "C3", where="post", lw=0.8, label="ECU silent (plant side)")
    if "strut" in rec:   # runs recorded before the bypass have neither
        ax[3].step(t[sel], rec["strut"][sel], "C2", where="post", lw=0.8, label="CMD_StrutActive applied (1 = bypass closed)")
        ax[3].plot(t[sel], rec["bypass_opening"][sel], "k", lw=0.6, label="plant bypass opening (0 closed .. 1 open)")
    for f in report["hil"]["faults"]:
        for a in ax:
            a.axvspan(f["start_ms"] / 1000, f["end_ms"] / 1000, color="r", alpha=0.12)
    ax[3].set_ylabel("state")
    ax[3].set_xlabel("t (s)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="upper right")
    if window is not None:
        ax[3].set_xlim(*window)
    return fig, ax


def make_plots(out: Path, p: Params, rec: dict[str, Any], report: dict[str, Any]) -> None:
    plt = pyplot()
    n = len(rec["r"])
    t = np.arange(n) * 1e-3
    off = np.load(out / "offline.npz") if (out / "offline.npz").exists() else None
    h = report["runs"]["hil"]
    ch = (report.get("relative_to_passive") or {}).get("hil", {}).get("rms_sprung_accel")
    title = (f"HIL {report['mode']} ({p.name}, {report['road']['spec']}): RMS accel "
             f"{h['rms_sprung_accel']:.3f} m/s²" + (f" ({100 * ch:+.1f} % vs passive)" if ch is not None else "")
             + f", force err where reachable {h.get('rms_force_error_reachable', float('nan')):.0f} N, "
             f"unreachable {100 * h.get('reference_unreachable_share', float('nan')):.0f} %, "
             f"unclipped {h.get('rms_force_error_unclipped', float('nan')):.0f} N")
    fig, ax = _time_traces(plt, t, rec, off, report)
    ax[0].set_title(title)
    save_figure(fig, out / "time_traces.png")
    window = zoom_window(n, report["hil"]["faults"])
    fig, ax = _time_traces(plt, t, rec, off, report, window)
    ax[0].set_title(f"{title}\nzoom {window[0]:.3f}-{window[1]:.3f} s (time_traces.png: the whole run)", fontsize=9)
    save_figure(fig, out / "time_traces_zoom.png")
    # zoom on force tracking
    fig, ax = plt.subplots(figsize=(10, 4))
    sel = (t >= 2.0) & (t < 2.3)
    # The reference the tracking metric compares with (plant_sim.sim.metrics), from the true state.
    rc = mt.clipped_reference(p.actuator, rec["r"][:n], rec["F"], rec["x"][:, 1] - rec["x"][:, 3])
    ax.plot(t[sel] + 1e-3, rec["r"][sel], "C0", label="r(k), drawn at k+1")
    ax.plot(t[sel] + 1e-3, rec["F"][1:][sel], "C3", lw=2.5, alpha=0.6, label="F(k+1)")
    ax.plot(t[sel] + 1e-3, rc[sel], "k--", lw=1, label="r(k) clipped to reachable")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("force (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, out / "force_tracking.png")


def print_summary(out: str | os.PathLike[str], rep: dict[str, Any]) -> None:
    h = rep["runs"]["hil"]
    tm = rep["hil"]["timing"]
    bus = rep["hil"]["bus"]
    tg = hil_targets.TARGETS
    lines = [f"HIL run: {out}"]
    lines.append(f"  {rep['mode']}, params {rep['params']}, road {rep['road']['spec']}, "
                 f"{tm['sim_s']:.1f} s simulated in {tm['node_wall_s']:.1f} s wall "
                 f"({tm['speed_vs_real_time']:.2f}x real time{', in the microVM' if tm['in_vm'] else ''})")
    if rep.get("scorecard"):
        lines += ["  " + ln for ln in scorecard.format_card(rep["scorecard"], where="HIL").splitlines()]
    lines.append("  saturation (% of periods): " + ", ".join(
        f"{run} {100 * m['saturation_share']:.0f}" for run, m in rep["runs"].items()))
    if rep["hil"]["offline_comparison"]:
        c = rep["hil"]["offline_comparison"]
        same = (abs(c["accel_rms_rel_diff"]) <= tg.offline_accel_rms_rel_diff_max
                and c["accel_error_rms_rel"] <= tg.offline_accel_error_rms_rel_max)
        lines.append(f"  HIL vs offline: accel RMS {100 * c['accel_rms_rel_diff']:+.2f} %, "
                     f"accel error {100 * c['accel_error_rms_rel']:.2f} % RMS (targets within "
                     f"+/-{100 * tg.offline_accel_rms_rel_diff_max:g} % and <= "
                     f"{100 * tg.offline_accel_error_rms_rel_max:g} %: {hil_targets.verdict(same)})")
        ft = c.get("force_tracking_from_active_hil")
        if ft:
            rel = ft.get("rms_force_error_reachable_rel", float("nan"))
            lines.append(f"  HIL force tracking from the first ACTIVE step: error where reachable "
                         f"{ft.get('rms_force_error_reachable', float('nan')):.1f} N ({100 * rel:.1f} %, target "
                         f"<= {100 * tg.tracking_reachable_rel_max:g} %: "
                         f"{hil_targets.verdict(rel <= tg.tracking_reachable_rel_max)}), unreachable "
                         f"{100 * ft.get('reference_unreachable_share', float('nan')):.1f} % of periods, unclipped "
                         f"{ft.get('rms_force_error_unclipped', float('nan')):.1f} N")
    if "bus_load_pct_sim_time" in bus:
        lines.append(f"  bus load {bus['bus_load_pct_sim_time']:.1f} % at 1 Mbit/s worst-case stuffing per "
                     f"simulated time ({bus['bus_load_pct_sim_time_with_rig']:.1f} % with RIG_Tick; "
                     f"{bus.get('bus_load_pct', 0):.1f} % of wall time; target <= {tg.bus_load_pct_max:g} %: "
                     f"{hil_targets.verdict(bus['bus_load_pct_sim_time'] <= tg.bus_load_pct_max)})")
    else:
        lines.append(f"  bus load {bus.get('bus_load_pct', 0):.1f} % at 1 Mbit/s worst-case stuffing "
                     f"({bus.get('bus_load_pct_with_rig', 0):.1f} % with RIG_Tick; target <= "
                     f"{tg.bus_load_pct_max:g} %: {hil_targets.verdict(bus.get('bus_load_pct', 0) <= tg.bus_load_pct_max)})")
    # the rig's own speed after the ride and the bus (a target of the rig, not of the car)
    if rep["mode"] != "realtime":
        if tm["in_vm"]:
            lines.append(f"  lockstep speed: target wall <= {tg.lockstep_vm_wall_per_sim_max:g}x simulated in the "
                         f"microVM: " + hil_targets.verdict(tm["node_wall_s"] <= tg.lockstep_vm_wall_per_sim_max * tm["sim_s"]))
        else:
            lines.append(f"  lockstep speed: target >= {tg.lockstep_native_speed_min:g}x real time: "
                         + hil_targets.verdict(tm["speed_vs_real_time"] >= tg.lockstep_native_speed_min))
    if "sensor_to_cmd_us_p99" in tm:
        lines.append(f"  sensor->command latency p50 {tm['sensor_to_cmd_us_p50']:.0f} us, "
                     f"p99 {tm['sensor_to_cmd_us_p99']:.0f} us (trace timestamps)")
    cons = rep["hil"]["consistency"]
    lines.append(f"  trace consistency: {'OK' if cons['all_ok'] else 'MISMATCH'}"
                 + ("" if cons["all_ok"] else " " + ", ".join(k for k, v in cons.items()
                                                                if isinstance(v, dict) and not v["ok"])))
    forged = max((f.get("forged_ticks", 0) for f in rep["hil"]["faults"]), default=0)
    if forged:
        lines.append(f"  faults judged on the plant node's RIG_Tick clock: {forged} forged RIG_Tick left out")
    for f in rep["hil"]["faults"]:
        lines.append(f"  fault {f['kind']:<8s} {f['target']:<8s} {f['start_ms']}-{f['end_ms']} ms: "
                     f"detect {f.get('detect_ms')} ms, left ACTIVE {f.get('left_active_ms')} ms, "
                     f"strut passive {f.get('passive_ms')} ms, 0 V {f.get('zero_v_ms')} ms, "
                     f"recovered {f.get('recover_ms')} ms "
                     f"-> {'OK' if f['ok'] else 'FAIL'}")
        sr = f.get("safe_state_ride")
        if sr:
            rl = sr["relative_to_passive"]
            lines.append(f"    safe state {sr['window_ms'][0]}-{sr['window_ms'][1]} ms vs the passive car: "
                         f"accel {100 * rl['rms_sprung_accel']:+.1f} %, tyre {100 * rl['rms_tire_deflection']:+.1f} %, "
                         f"travel {100 * rl['rms_susp_travel']:+.1f} % (bound +/-{100 * sr['tolerance']:.0f} %) "
                         f"-> {'OK' if sr['ok'] else 'FAIL'}")
    print("\n".join(lines), flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim rig", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="seed")
    ap.add_argument("--road", default=DEFAULT_ROAD)
    ap.add_argument("--duration", type=float, default=None, help="s (default: the road's)")
    ap.add_argument("--faults", default="")
    ap.add_argument("--realtime", action="store_true")
    ap.add_argument("--mode", default="tdc", choices=("tdc", "open_loop"))
    add_bus_arguments(ap, channel=os.environ.get("HIL_IFACE", "vcan0"))
    ap.add_argument("--vecu", default=None)
    ap.add_argument("--auth-key", default=str(SECOC_TEST_KEY), metavar="FILE",
                    help="key file of the aggregated MAC for vecu and the node (default: the rig's "
                         "test key, plant_sim/hil/secoc_test.key)")
    ap.add_argument("--no-auth", action="store_true", help="no PLANT_Auth / ECU_Auth on the bus")
    ap.add_argument("--name", default=None)
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--no-offline", action="store_true")
    ap.add_argument("--no-analysis", action="store_true",
                    help="bus run only (make hil analyses on the host, outside the microVM)")
    ap.add_argument("--analyse", metavar="RUN_DIR", help="analyse a finished run (no bus needed); "
                    "build/hil/latest then points at it")
    ap.add_argument("--offline-only", action="store_true",
                    help="only compute (and cache) the offline reference of this scenario")
    ap.add_argument("--check-args", action="store_true",
                    help="only check the drive's arguments (params, road, duration, faults, interface, "
                         "vecu) and exit: make hil does this on the host before it boots the microVM")
    a = ap.parse_args(argv)
    try:
        return _main(a)
    except Interrupted as e:      # the run directory is kept and marked incomplete (logged)
        sig = {s.name: s for s in STOP_SIGNALS}.get(str(e))
        return 128 + sig if sig else 1
    except console.USER_ERRORS + (RigError, AdapterError, FaultError, secoc.SecocError) as e:
        return console.fail("plant-sim rig", e)


def _main(a: argparse.Namespace) -> int:
    if a.check_args:
        p, _, n, faults = scenario_inputs(a.params, a.road, a.duration, a.faults)
        check_interface(a.interface)
        vecu = Path(a.vecu) if a.vecu else default_vecu(a.params)
        if not vecu.exists():
            raise RigError(f"virtual ECU {vecu} not built (make hil-vecu PARAMS={p.name})")
        if not a.no_auth:
            secoc.load_key(a.auth_key)
        log(f"arguments OK: params {p.name}, road {a.road} ({n} samples), {len(faults)} fault(s), vecu {vecu}")
        return 0
    if a.offline_only:
        p, rd, n, _ = scenario_inputs(a.params, a.road, a.duration, a.faults)
        offline_reference(p, rd if n == len(rd) else _cut_road(rd, n), a.mode,
                          design.controller_config(p, mode=a.mode))
        log(f"offline reference cached for {p.name} {a.road} ({n} samples, {a.mode})")
        return 0
    if a.analyse:
        rep = analyse_dir(a.analyse, plots=not a.no_plots, offline=not a.no_offline)
    elif a.no_analysis:
        run(params=a.params, road=a.road, duration=a.duration, faults=a.faults, realtime=a.realtime,
            mode=a.mode, iface=a.channel, vecu=a.vecu, name=a.name, analysis=False,
            interface=a.interface, auth_key=None if a.no_auth else a.auth_key)
        return 0
    else:
        rep = run(params=a.params, road=a.road, duration=a.duration, faults=a.faults, realtime=a.realtime,
                  mode=a.mode, iface=a.channel, vecu=a.vecu, name=a.name, plots=not a.no_plots,
                  offline=not a.no_offline, interface=a.interface,
                  auth_key=None if a.no_auth else a.auth_key)
    ok = rep["hil"]["consistency"]["all_ok"] and all(f["ok"] for f in rep["hil"]["faults"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
