"""scripts/bypass_reentry.py [SET ...] - Activation transient with the bypass: close it with the loop's first ACTIVE step (A, as built)
or pre-close it during the last 10 ms of the 20 ms qualification at 0 V (B). Offline: the real
fixed-point core (FxCore) + the plant with its bypass, started mid-road from the safe-state car
(20 starts, 0.5-9 s of the make-sim road). Numbers in docs/firmware-core.md ("Strut bypass").

    PYTHONPATH=. .venv/bin/python scripts/bypass_reentry.py authority low_leak seed
    ROAD=iso8608:C:20:10:1 PYTHONPATH=. .venv/bin/python scripts/bypass_reentry.py seed

The road (env ROAD) defaults to the HIL tests' class B at 10 m/s (tests/hil/scenarios.py), where
every set's strut runs active; a start whose strut never closes within 150 ms is counted, not timed.
"""
import ctypes, os, sys
import numpy as np
from plant_sim.control.fxcore import FxCore
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant
from plant_sim.physics.sensors import StrutSensors
from plant_sim.physics import roads

rd = roads.from_spec(os.environ.get("ROAD", "iso8608:B:10:10:1"))
for s in sys.argv[1:]:
    p = load_params(s)
    # the safe-state car (valve 0 V, bypass open) over the road: initial conditions
    pl = Plant(p); pl.reset(bypass_opening=1.0)
    st = []
    for k in range(len(rd)):
        st.append((pl.x.copy(), pl.p_load)); pl.step(0.0, rd.zr_dot[k], bypass_open=True)
    res = {"A": [], "B": []}
    never = {"A": 0, "B": 0}
    for k0 in range(500, 9500, 450):
        for var in ("A", "B"):
            core = FxCore(s, "tdc"); core.lib.ecu_strut_active.restype = ctypes.c_bool
            sens = StrutSensors(p, seed=7)
            pl = Plant(p); pl.reset(x0=st[k0][0], p_load=st[k0][1], bypass_opening=1.0)
            F, r, u, acc, act = [pl.force], [], [], [], None
            for j in range(150):
                k = k0 + j
                rr, uu = core.step(sens.measure(pl))
                strut = bool(core.lib.ecu_strut_active(core._ecu))
                if act is None and strut:
                    act = j
                if var == "B" and act is None and j >= 10:
                    strut = True
                pl.step(uu, rd.zr_dot[k], bypass_open=not strut)
                F.append(pl.force); r.append(rr); u.append(uu); acc.append(pl.sprung_accel)
            F, r, u, acc = map(np.array, (F, r, u, acc))
            if act is None:
                never[var] += 1
                continue
            e = F[act + 1:act + 51] - r[act:act + 50]
            res[var].append((np.sqrt(np.mean(e ** 2)), np.abs(e).max(), np.abs(u[act:act + 30]).max(),
                             np.mean(np.abs(u[act:act + 30]) >= 9.999), np.abs(acc[act - 10:act + 50]).max(),
                             np.sqrt(np.mean(r[act:act + 50] ** 2))))
    for var, v in res.items():
        a = np.array(v)
        print(f"{s} {var}: 50 ms after activation: RMS force error mean {a[:,0].mean():.0f} N (max {a[:,0].max():.0f}), "
              f"peak |error| mean {a[:,1].mean():.0f} N; first 30 ms: max|u| mean {a[:,2].mean():.2f} V, saturated "
              f"{100*a[:,3].mean():.0f} %; peak |accel| mean {a[:,4].mean():.2f} m/s2; RMS r {a[:,5].mean():.0f} N; {len(a)} starts"
              f" ({never[var]} never active)" if len(a) else f"{s} {var}: never active ({never[var]} starts)")
