"""The real firmware core (firmware/core, fixed point) driven from Python through ctypes.

The core is built per parameter set into build/fxcore/<set>/libfxcore.so by mk/report.mk (its
configuration is compiled in from the design tool's header), together with the thin entry point
plant_sim/evaluation/fxcore_shim.c, which only exposes that compiled-in configuration (one copy per
force-loop mode). Everything else goes through the public API of firmware/core/ecu.h, exactly as
a port uses it:

    for each sensor sample k (t = k ms):
        frames = Codec.encode_sensors(readings, counter=k)           # plant_sim/bus/codec.py, from the DBC
        ecu_receive(frame) for both frames, at now_us = k*1000
        n = ecu_step(now_us, tx, 2)                                    # ECU_ValveCmd (+ ECU_Status)
        u = CMD_Voltage decoded (CRC checked) from the ECU_ValveCmd frame = what the valve gets

    core = FxCore("seed", mode="tdc")     # or mode="open_loop" (the paper's "TDC OFF")
    r, u = core.step(meas)                # meas: plant_sim.physics.sensors.StrutMeasurement

The supervisor is the real one: the first `qual_us` (20 ms) after reset the core is in INIT and
commands 0 V, then ACTIVE. `r` is the LQR force reference at the core's full resolution
(ecu_force_ref_q16_n), `u` the valve voltage in V as carried by the frame.
"""
from __future__ import annotations

import ctypes
import os
import subprocess
import threading
from collections.abc import Mapping
from pathlib import Path

import can

from plant_sim.bus.codec import Codec
from plant_sim.dbcfile import value_table

from plant_sim.paths import ROOT
from plant_sim.physics.sensors import StrutMeasurement
FXCORE_DIR = ROOT / "build" / "fxcore"
MODES = {"tdc": 0, "open_loop": 1}
STATES = value_table("ECU_Status", "ST_State")
Q16 = 65536.0

_lock = threading.Lock()
_built: set[str] = set()
_libs: dict[Path, ctypes.CDLL] = {}
_installed: dict[str, Path] = {}   # variant -> a library this process was handed (use_library)


class FxCoreError(RuntimeError):
    """The core library could not be built/loaded, or the core refused its configuration."""


class Frame(ctypes.Structure):
    """ecu_frame_t of firmware/core/ecu_port.h."""
    _fields_ = [("id", ctypes.c_uint32), ("dlc", ctypes.c_uint8), ("data", ctypes.c_uint8 * 8)]


def lib_path(variant: str) -> Path:
    return FXCORE_DIR / variant / "libfxcore.so"


def build(variant: str = "seed", quiet: bool = True) -> Path:
    """Build (make decides whether anything is stale) and return the library of a variant:
    a parameter-set name, or '<set>--<tag>' whose build/fxcore/<set>--<tag>/controller.toml
    replaces the default controller tuning."""
    with _lock:
        path = lib_path(variant)
        if variant not in _built:
            cmd = ["make", "--no-print-directory", "-C", str(ROOT), "fxcore-lib",
                   f"FXCORE_SET={variant}"]
            if quiet:
                cmd.insert(1, "-s")
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0 or not path.exists():
                raise FxCoreError(f"building the core for {variant!r} failed:\n{res.stdout}{res.stderr}")
            _built.add(variant)
        return path


def use_library(variant: str, path: Path) -> None:
    """Load `variant` from `path` in this process instead of building it: a process that got the
    library from elsewhere (a Dask worker on another machine, plant_sim.evaluation.cluster)."""
    with _lock:
        _installed[variant] = Path(path)


def load(variant: str = "seed") -> ctypes.CDLL:
    path = _installed.get(variant) or build(variant)
    if path in _libs:
        return _libs[path]
    lib = ctypes.CDLL(str(path), mode=os.RTLD_LOCAL)
    lib.fxcore_sizeof_ecu.restype = ctypes.c_size_t
    lib.fxcore_sizeof_frame.restype = ctypes.c_size_t
    lib.fxcore_config.restype = ctypes.c_void_p
    lib.fxcore_config.argtypes = [ctypes.c_uint8]
    lib.fxcore_params_name.restype = ctypes.c_char_p
    lib.fxcore_config_word.restype = ctypes.c_int32
    lib.fxcore_config_word.argtypes = [ctypes.c_uint8, ctypes.c_uint8]
    lib.ecu_init.restype = ctypes.c_int
    lib.ecu_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.ecu_receive.restype = ctypes.c_int
    lib.ecu_receive.argtypes = [ctypes.c_void_p, ctypes.POINTER(Frame), ctypes.c_uint32]
    lib.ecu_step.restype = ctypes.c_uint8
    lib.ecu_step.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.POINTER(Frame), ctypes.c_uint8]
    for name in ("ecu_valve_q16_mv", "ecu_force_ref_q16_n"):
        getattr(lib, name).restype = ctypes.c_int32
        getattr(lib, name).argtypes = [ctypes.c_void_p]
    lib.ecu_state.restype = ctypes.c_uint8
    lib.ecu_state.argtypes = [ctypes.c_void_p]
    lib.fxcore_strut_active.restype = ctypes.c_bool
    lib.fxcore_strut_active.argtypes = [ctypes.c_void_p]
    lib.fxcore_detune.restype = ctypes.c_uint8
    lib.fxcore_detune.argtypes = [ctypes.c_void_p]
    lib.ecu_fault_flags.restype = ctypes.c_uint32     # the 32-bit fault word (ecu.h)
    lib.ecu_fault_flags.argtypes = [ctypes.c_void_p]
    lib.ecu_auth_fault.restype = None                 # the aggregated MAC's verdict (ecu.h)
    lib.ecu_auth_fault.argtypes = [ctypes.c_void_p]
    if lib.fxcore_sizeof_frame() != ctypes.sizeof(Frame):
        raise FxCoreError("ecu_frame_t layout differs from plant_sim.control.fxcore.Frame")
    _libs[path] = lib
    return lib


class FxCore:
    """One ECU instance of the fixed-point core. `variant`: parameter-set name (see build())."""

    def __init__(self, variant: str = "seed", mode: str = "tdc", codec: Codec | None = None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {tuple(MODES)}, got {mode!r}")
        self.variant, self.mode = variant, mode
        self.lib = load(variant)
        self.codec = codec or Codec()
        n = (self.lib.fxcore_sizeof_ecu() + 7) // 8
        self._ecu = (ctypes.c_uint64 * n)()
        self._cfg = self.lib.fxcore_config(MODES[mode])
        self._rx = Frame()
        self._tx = (Frame * 2)()
        self.params_name = self.lib.fxcore_params_name().decode()
        self.reset()

    # compiled-in values (cross-checks)
    @property
    def g_V_per_N(self) -> float:
        return self.lib.fxcore_config_word(MODES[self.mode], 0) / Q16 / 1000.0

    @property
    def gamma_max_N_per_V(self) -> float:
        return self.lib.fxcore_config_word(MODES[self.mode], 1) / Q16

    @property
    def force_limit_N(self) -> float:
        return self.lib.fxcore_config_word(MODES[self.mode], 2) / Q16

    @property
    def t_over_tau_e(self) -> float:
        return self.lib.fxcore_config_word(MODES[self.mode], 4) / float(1 << 30)

    @property
    def qual_s(self) -> float:
        return self.lib.fxcore_config_word(MODES[self.mode], 5) * 1e-6

    def reset(self) -> None:
        st = self.lib.ecu_init(self._ecu, self._cfg)
        if st != 0:
            raise FxCoreError(f"ecu_init refused the compiled-in configuration of {self.variant!r} "
                              f"(status {st})")
        self.k = 0
        self.counter = 0

    # ------------------------------------------------------------------ the port's job
    def receive(self, msg: can.Message, now_us: int) -> int:
        f = self._rx
        data = bytes(msg.data)
        f.id = msg.arbitration_id
        f.dlc = len(data)
        ctypes.memmove(f.data, data, len(data))
        return self.lib.ecu_receive(self._ecu, ctypes.byref(f), now_us & 0xFFFFFFFF)

    def tick(self, now_us: int) -> list[can.Message]:
        n = self.lib.ecu_step(self._ecu, now_us & 0xFFFFFFFF, self._tx, 2)
        return [can.Message(arbitration_id=self._tx[i].id, is_extended_id=False,
                            data=bytes(self._tx[i].data[:self._tx[i].dlc])) for i in range(n)]

    def auth_fault(self) -> None:
        """ecu_auth_fault: the aggregated MAC is blocked, the next step's inputs are void."""
        self.lib.ecu_auth_fault(self._ecu)

    def step(self, meas: StrutMeasurement, faults: Mapping[str, bool] | None = None) -> tuple[float, float]:
        """One control period on the strut's readings: encode, receive, step, decode the command.
        Returns (r [N], u [V])."""
        now = self.k * 1000
        for msg in self.codec.encode_sensors(meas, self.counter, faults):
            self.receive(msg, now)
        tx = self.tick(now)
        cmd = self.codec.decode(tx[0])           # raises BusError on a CRC/DLC error
        self.k += 1
        self.counter = (self.counter + 1) % 16
        return self.force_ref, float(cmd["CMD_Voltage"])

    # ------------------------------------------------------------------ observation
    @property
    def force_ref(self) -> float:
        return self.lib.ecu_force_ref_q16_n(self._ecu) / Q16

    @property
    def valve_V(self) -> float:
        return self.lib.ecu_valve_q16_mv(self._ecu) / Q16 / 1000.0

    @property
    def strut_active(self) -> bool:
        """Bypass closed (strut active): the scheduler's request while ACTIVE; False = bypass open."""
        return bool(self.lib.fxcore_strut_active(self._ecu))

    @property
    def state(self) -> str:
        return STATES[self.lib.ecu_state(self._ecu)]

    @property
    def detune(self) -> int:
        """Halvings of the TDC feedback the oscillation monitor applies now, provisional ones
        (learnt on faulty inputs, not reported as DETUNED) included."""
        return int(self.lib.fxcore_detune(self._ecu))

    @property
    def fault_flags(self) -> int:
        return self.lib.ecu_fault_flags(self._ecu)
