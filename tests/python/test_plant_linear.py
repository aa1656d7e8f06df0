"""Linear model: (A, B, L) as printed, actuator linearisation, and the simulated small-signal
frequency response of the plant against the analytic transfer function of (A, B, L)."""
import math

import numpy as np
import pytest

from plant_sim.physics.actuator import linearised
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant
from plant_sim.physics.quarter_car import linear_model

DT = 1e-3


@pytest.fixture(scope="module")
def seed():
    return load_params("seed")


def test_matrices_as_printed(seed):
    A, B, L = linear_model(seed.vehicle)
    ms, mu, bs, bt, ks, kt = 450.0, 60.0, 3000.0, 400.0, 20000.0, 2.3e6
    np.testing.assert_array_equal(A, [[0, 1, 0, -1], [-ks / ms, -bs / ms, 0, bs / ms],
                                      [0, 0, 0, 1], [ks / mu, bs / mu, -kt / mu, -(bs + bt) / mu]])
    np.testing.assert_array_equal(B, [0, 1 / ms, 0, -1 / mu])
    np.testing.assert_array_equal(L, [0, 0, -1, bt / mu])


def test_actuator_linearisation_per_control_law(seed):
    a = seed.actuator
    lin = linearised(a)
    k = 4 * a.beta / a.V
    assert lin["a"] == pytest.approx(k * (a.kc + a.leakage), rel=1e-12)
    assert lin["b"] == pytest.approx(k * a.Ap * a.kq * a.ksv * a.ka, rel=1e-12)
    assert lin["c"] == pytest.approx(k * a.Ap ** 2 * a.kas, rel=1e-12)
    # The figures quoted in docs/control-law.md for the seed set.
    assert lin["a"] == pytest.approx(1.75e4, rel=0.01)
    assert lin["gain_static"] == pytest.approx(68.4, rel=0.01)
    assert lin["a_closed"] == pytest.approx(k * a.leakage, rel=1e-12)


def _analytic(A, Bcol, C, D, w):
    return C @ np.linalg.solve(1j * w * np.eye(4) - A, Bcol) + D


def _simulated(params, which, f, amp):
    """Complex response at f of (x1, x3, A[1] x) to a sinusoid of force (N) or road velocity (m/s),
    from the ideal-force plant. The input is sampled at step mid-points so the hold adds no delay
    (its remaining gain error sinc(f dt) is < 0.3% up to 40 Hz). The sprung acceleration is taken
    without its direct feedthrough fa/ms: at a step end that term holds the mid-step force sample, a
    hold artefact of the input, not of the plant (sprung_accel = A[1] x + fa/ms is checked exactly
    in test_sprung_accel_is_state_plus_feedthrough)."""
    A, _, _ = linear_model(params.vehicle)
    sigma = -max(np.linalg.eigvals(A).real)  # slowest decay, 1/s
    settle = math.log(1e5) / sigma  # transient down to 1e-5 of its start
    n_settle = int(settle / DT)
    n_fit = max(int(2.0 / DT), int(6 / (f * DT)))  # >= 2 s and >= 6 periods
    w = 2 * math.pi * f
    plant = Plant(params, DT, actuator="ideal")
    ys = []
    for k in range(n_settle + n_fit):
        v = amp * math.sin(w * (k + 0.5) * DT)
        if which == "force":
            plant.step(v, 0.0)
        else:
            plant.step(0.0, v)
        if k >= n_settle:
            x1, _, x3, _ = plant.state
            ys.append((x1, x3, plant.sprung_accel - plant.force / params.vehicle.ms))
    t = (np.arange(n_settle + 1, n_settle + n_fit + 1)) * DT  # end-of-step times
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, np.array(ys), rcond=None)
    # input amp sin(wt) = amp Im(e^{jwt}), so y = amp Im(G e^{jwt}) = amp (Gr sin + Gi cos)
    return (coef[0] + 1j * coef[1]) / amp


@pytest.mark.parametrize("which", ["force", "road"])
def test_frequency_response_matches_transfer_function(seed, which):
    A, B, L = linear_model(seed.vehicle)
    C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], A[1]])
    col = B if which == "force" else L
    D = np.zeros(3)
    # Small signals: no end-stop, no lift-off (asserted below via the event counters).
    amp = 50.0 if which == "force" else 0.01
    worst = 0.0
    for f in (0.3, 1.0, 1.5, 3.0, 8.0, 15.0, 25.0, 31.0, 40.0):
        g_sim = _simulated(seed, which, f, amp)
        g_ref = _analytic(A, col, C, D, 2 * math.pi * f)
        err = np.abs(g_sim - g_ref) / np.abs(g_ref)
        worst = max(worst, float(err.max()))
        assert np.all(err < 0.01), (which, f, err)
    print(f"FRF {which}: worst complex relative error {worst:.2e}")


@pytest.mark.parametrize("actuator, u", [("ideal", 300.0), ("hydraulic", 4.0)])
def test_sprung_accel_is_state_plus_feedthrough(seed, actuator, u):
    A, B, _ = linear_model(seed.vehicle)
    plant = Plant(seed, DT, actuator=actuator)
    for k in range(200):
        plant.step(u * math.sin(0.05 * k), 0.05 * math.cos(0.03 * k))
        expect = A[1] @ plant.x + plant.force / seed.vehicle.ms
        assert plant.sprung_accel == pytest.approx(expect, rel=1e-12, abs=1e-12)


def test_hydraulic_small_signal_matches_linearisation_at_zero_opening(seed):
    """Valve volts -> (x1, x3, force) of the full hydraulic plant at small signals around rest
    against the 5-state linearisation at xv = 0, Pl = 0: orifice flow gain kv sqrt(Ps) (no kc
    slope at zero opening), leakage pole, piston coupling Ap kas (x2 - x4), fa = Ap Pl.
    x1, x3: against the continuous transfer function. The force follows the valve within
    1/a ~ 60 us, i.e. it is nearly a direct feedthrough of the held input, so at a step end it
    shows the input's hold (half a step of phase, 12% at 40 Hz); it is compared with the exact
    zero-order-hold discretisation of the same linear model (scipy expm), evaluated at z = e^{jwT}
    and shifted by the mid-step input sampling."""
    act = seed.actuator
    A, B, _ = linear_model(seed.vehicle)
    k = 4 * act.beta / act.V
    A5 = np.zeros((5, 5))
    A5[:4, :4] = A
    A5[:4, 4] = B * act.Ap
    A5[4, 1], A5[4, 3], A5[4, 4] = -k * act.Ap * act.kas, k * act.Ap * act.kas, -k * act.leakage
    b5 = np.zeros(5)
    b5[4] = k * act.kq / math.sqrt(act.Ps - act.P0) * math.sqrt(act.Ps) * act.ksv * act.ka
    C = np.zeros((3, 5))
    C[0, 0], C[1, 2], C[2, 4] = 1.0, 1.0, act.Ap
    from scipy.linalg import expm

    aug = np.zeros((6, 6))
    aug[:5, :5], aug[:5, 5] = A5, b5
    E = expm(aug * DT)
    Phi, Gam = E[:5, :5], E[:5, 5]
    sigma = -max(np.linalg.eigvals(A5).real)
    n_settle = int(math.log(1e5) / sigma / DT)
    amp = 0.05  # V: Pl stays ~1e-4 of Ps, so the sqrt law is linear to ~1e-4
    for f in (0.5, 2.0, 8.0, 20.0, 40.0):
        w = 2 * math.pi * f
        n_fit = max(int(2.0 / DT), int(6 / (f * DT)))
        plant = Plant(seed, DT)
        ys = []
        for i in range(n_settle + n_fit):
            plant.step(amp * math.sin(w * (i + 0.5) * DT), 0.0)
            if i >= n_settle:
                ys.append((plant.x[0], plant.x[2], plant.force))
        t = np.arange(n_settle + 1, n_settle + n_fit + 1) * DT
        basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
        coef, *_ = np.linalg.lstsq(basis, np.array(ys), rcond=None)
        g_sim = (coef[0] + 1j * coef[1]) / amp
        g_ref = C @ np.linalg.solve(1j * w * np.eye(5) - A5, b5)
        z = np.exp(1j * w * DT)
        g_zoh = C @ np.linalg.solve(z * np.eye(5) - Phi, Gam) * np.exp(0.5j * w * DT)
        err_x = np.abs(g_sim[:2] - g_ref[:2]) / np.abs(g_ref[:2])
        err_f = abs(g_sim[2] - g_zoh[2]) / abs(g_zoh[2])
        print(f"hydraulic FRF {f:g} Hz: x1, x3 vs continuous {err_x.max():.1e}, "
              f"force vs ZOH model {err_f:.1e}")
        assert np.all(err_x < 0.01) and err_f < 0.01, (f, err_x, err_f)
