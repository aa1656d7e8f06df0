/* bench_double.c - the same control step in double precision, for comparison with the
 * fixed-point core: identical frame validation (DLC, CRC, counter, fault bit, plausibility from the DBC,
 * timeout) and packing (cantools + CRC), the state estimator (est.h's filter on the generated
 * gains, in double), LQR + TDC with its oscillation monitor in double per docs/control-law.md. */
#include "bench_common.h"
#include "ctl_config.h"
#include <string.h>
#include "est.h"

typedef struct {
    double x[4], f, xm, f_prev, vrel_prev, dv_prev, ua, r, du_prev, share;
    int pos_age, neg_age, detune;
    uint8_t last_counter[2];
    uint32_t last_us[2];
    uint8_t cmd_counter, chs_counter;
    uint32_t steps;
    int active;
} dbl_t;

typedef struct {
    double k[4], f_lim, v_max, am, ae, g, ct, ph, lead, ol_g, ol_p, osc_thr, osc_swing, osc_trip, osc_alpha;
    int osc_window, osc_max;
} dbl_cfg_t;

/* the estimator in double: coefficients of est_config_t scaled to reals, state in counts */
typedef struct {
    double delag[EST_NY], c[EST_NY][EST_NZ], dd[EST_NY], h[EST_NY], m[EST_NZ][EST_NY];
    double phi[EST_NX][EST_NX], gam[EST_NX], e[EST_NX], kt, bt, f0, ap;
    int lift_off;
} dbl_est_cfg_t;

typedef struct {
    double z[EST_NZ], post[EST_NZ], y_prev[EST_NY], y[EST_NY], pa, pb;
    int started;
} dbl_est_t;

static dbl_t d;
static dbl_cfg_t dc;
static dbl_est_cfg_t dec;
static dbl_est_t de;
static const double x_scale[4] = { 1e-5, 1e-4, 1e-6, 2e-4 };

static void est_cfg_from(const est_config_t *e)
{
    for (unsigned i = 0U; i < EST_NY; i++) {
        dec.delag[i] = ldexp((double)e->delag_q28[i], -28);
        dec.dd[i] = ldexp((double)e->d_q28[i], -28);
        dec.h[i] = ldexp((double)e->h_q28[i], -28);
        for (unsigned j = 0U; j < EST_NZ; j++) {
            dec.c[i][j] = ldexp((double)e->c_q28[i][j], -28);
            dec.m[j][i] = ldexp((double)e->m_q26[j][i], -26);
        }
    }
    for (unsigned i = 0U; i < EST_NX; i++) {
        for (unsigned j = 0U; j < EST_NX; j++) {
            dec.phi[i][j] = ldexp((double)e->phi_q30[i][j], -30);
        }
        dec.gam[i] = ldexp((double)e->gam_q30[i], -30);
        dec.e[i] = ldexp((double)e->e_q30[i], -30);
    }
    dec.kt = ldexp((double)e->kt_q24, -24);
    dec.bt = ldexp((double)e->bt_q24, -24);
    dec.f0 = ldexp((double)e->f0_static_n, -16);
    dec.ap = ldexp((double)e->ap_lsb_q16, -16);
    dec.lift_off = e->lift_off ? 1 : 0;
}

static double est_lift(const double z[EST_NZ])
{
    const double v = dec.kt * z[EST_Z_X3] + dec.bt * (z[EST_Z_X4] - z[EST_Z_W]) - dec.f0;
    return (dec.lift_off && (v > 0.0)) ? v : 0.0;
}

/* est_step in double on the newest readings: x_hat (SI) into d.x, the force into d.f */
static void est_run(void)
{
    const double f = dec.ap * (de.pa - de.pb);
    double yf[EST_NY], e[EST_NY];
    if (!de.started) {
        memcpy(de.y_prev, de.y, sizeof de.y);
        de.started = 1;
    }
    for (unsigned i = 0U; i < EST_NY; i++) {
        yf[i] = de.y[i] + dec.delag[i] * (de.y[i] - de.y_prev[i]);
        de.y_prev[i] = de.y[i];
    }
    const double dz = est_lift(de.z);
    for (unsigned i = 0U; i < EST_NY; i++) {
        double pred = dec.dd[i] * f + dec.h[i] * dz;
        for (unsigned j = 0U; j < EST_NZ; j++) {
            pred += dec.c[i][j] * de.z[j];
        }
        e[i] = yf[i] - pred;
    }
    for (unsigned j = 0U; j < EST_NZ; j++) {
        de.post[j] = de.z[j] + dec.m[j][0] * e[0] + dec.m[j][1] * e[1] + dec.m[j][2] * e[2];
    }
    const double dp = est_lift(de.post);
    for (unsigned i = 0U; i < EST_NX; i++) {
        double acc = de.post[i] + dec.gam[i] * (f + de.post[EST_Z_F0]) + dec.e[i] * dp;
        for (unsigned j = 0U; j < EST_NX; j++) {
            acc += dec.phi[i][j] * de.post[j];
        }
        de.z[i] = acc;
        d.x[i] = de.post[i] * x_scale[i];
    }
    for (unsigned i = EST_NX; i < EST_Z_W; i++) {
        de.z[i] = de.post[i];
    }
    de.z[EST_Z_W] = 0.0;
    d.f = f;
}

static double sat(double v, double lim)
{
    return (v > lim) ? lim : ((v < -lim) ? -lim : v);
}

static int rx(const ecu_frame_t *f, uint32_t now)
{
    const int row = (f->id == 0x101U) ? 0 : ((f->id == 0x102U) ? 1 : -1);
    if ((row < 0) || (f->dlc != ((row == 0) ? 8U : 6U)) ||
        (ecu_crc8_e2e((uint16_t)f->id, &f->data[1], (uint8_t)(f->dlc - 1U)) != f->data[0])) {
        return -1;
    }
    const uint8_t c = (uint8_t)(f->data[1] & 15U);
    const uint8_t delta = (uint8_t)((uint8_t)(c - d.last_counter[row]) & 15U);
    d.last_counter[row] = c;
    if ((delta == 0U) || (delta > 3U)) {
        return -1;
    }
    if (row == 0) {
        struct suspension_plant_chassis_t m;
        (void)suspension_plant_chassis_unpack(&m, f->data, SUSPENSION_PLANT_CHASSIS_LENGTH);
        if ((m.chs_sensor_fault != 0U) || !suspension_plant_chassis_chs_body_accel_is_in_range(m.chs_body_accel) ||
            !suspension_plant_chassis_chs_wheel_accel_is_in_range(m.chs_wheel_accel) ||
            !suspension_plant_chassis_chs_travel_is_in_range(m.chs_travel)) {
            return -1;
        }
        de.y[0] = m.chs_body_accel; de.y[1] = m.chs_wheel_accel; de.y[2] = m.chs_travel;
        d.chs_counter = m.chs_counter;
    } else {
        struct suspension_plant_actuator_t m;
        (void)suspension_plant_actuator_unpack(&m, f->data, SUSPENSION_PLANT_ACTUATOR_LENGTH);
        if ((m.act_sensor_fault != 0U) || !suspension_plant_actuator_act_pressure_a_is_in_range(m.act_pressure_a) ||
            !suspension_plant_actuator_act_pressure_b_is_in_range(m.act_pressure_b)) {
            return -1;
        }
        de.pa = m.act_pressure_a; de.pb = m.act_pressure_b;
    }
    d.last_us[row] = now;
    return 0;
}

/* The oscillation monitor of docs/control-law.md on the applied voltage u. */
static void monitor(double u)
{
    const double du = u - d.ua;
    int event = ((du > dc.osc_thr) && (d.du_prev < -dc.osc_thr)) ||
                ((du < -dc.osc_thr) && (d.du_prev > dc.osc_thr));
    d.pos_age = (d.pos_age < 255) ? d.pos_age + 1 : 255;
    d.neg_age = (d.neg_age < 255) ? d.neg_age + 1 : 255;
    if (u >= dc.osc_swing) {
        d.pos_age = 0;
    } else if (u <= -dc.osc_swing) {
        d.neg_age = 0;
    }
    event = event || ((d.pos_age <= dc.osc_window) && (d.neg_age <= dc.osc_window));
    d.share += dc.osc_alpha * ((event ? 1.0 : 0.0) - d.share);
    if ((d.share > dc.osc_trip) && (d.detune < dc.osc_max)) {
        d.detune++;
        d.share = 0.0;
    }
    d.du_prev = du;
}

static int step(uint32_t now, ecu_frame_t *tx)
{
    const int ok = ((now - d.last_us[0]) <= 3500U) && ((now - d.last_us[1]) <= 3500U);
    double u = 0.0;
    d.r = 0.0;
    if (ok) {
        est_run();
    } else {
        memset(&de.z, 0, sizeof de.z);
        de.started = 0;
    }
    if (ok && (d.active < 0)) {
        d.xm = d.f; d.f_prev = d.f; d.vrel_prev = d.x[1] - d.x[3]; d.dv_prev = 0.0; d.ua = 0.0;
        d.active = 1;
    }
    if (ok && d.active) {
        const double vrel = d.x[1] - d.x[3];
        d.r = sat(-(dc.k[0] * d.x[0] + dc.k[1] * d.x[1] + dc.k[2] * d.x[2] + dc.k[3] * d.x[3]), dc.f_lim);
        const double dxm = dc.am * (d.r - d.xm);
        const double e = d.xm - d.f;
        const double fb = (-dc.ph * (d.f - d.f_prev) + dxm + dc.ae * e) / ldexp(1.0, d.detune);
        const double dv = vrel - d.vrel_prev;
        u = d.ua + dc.g * (fb + dc.ct * (dv + dc.lead * (dv - d.dv_prev)));
        d.dv_prev = dv;
        u = sat(u, dc.v_max);
        if (dc.osc_max > 0) {
            monitor(u);
        }
        d.xm += dxm;
        d.f_prev = d.f;
        d.vrel_prev = vrel;
    }
    d.ua = u;
    /* CMD_StrutActive: the bench double runs the law from its first step (no supervisor) */
    struct suspension_ecu_valve_cmd_t m = { 0U, d.cmd_counter, d.chs_counter,
        (int16_t)lround(u * 1000.0), (int16_t)lround(d.r),
        SUSPENSION_ECU_VALVE_CMD_CMD_STRUT_ACTIVE_BYPASS_CLOSED_ACTIVE_CHOICE };
    tx[0].id = SUSPENSION_ECU_VALVE_CMD_FRAME_ID;
    tx[0].dlc = SUSPENSION_ECU_VALVE_CMD_LENGTH;
    (void)suspension_ecu_valve_cmd_pack(tx[0].data, &m, SUSPENSION_ECU_VALVE_CMD_LENGTH);
    tx[0].data[0] = ecu_crc8_e2e(0x80U, &tx[0].data[1], (uint8_t)(SUSPENSION_ECU_VALVE_CMD_LENGTH - 1U));
    d.cmd_counter = (uint8_t)((d.cmd_counter + 1U) & 15U);
    int n = 1;
    if ((d.steps % 10U) == 0U) {
        struct suspension_ecu_status_t s = { 0U, 0U, 1U, 0U, 0U, 0U, 0U, 0U, 0U, 0U };
        tx[1].id = 0x300U;
        tx[1].dlc = 8U;
        (void)suspension_ecu_status_pack(tx[1].data, &s, 8U);
        tx[1].data[0] = ecu_crc8_e2e(0x300U, &tx[1].data[1], 7U);
        n = 2;
    }
    d.steps++;
    return n;
}

int main(int argc, char **argv)
{
    static const ecu_config_t c = CTL_CONFIG_INIT;
    ecu_frame_t tx[2];
    long sum_mv = 0;
    if ((argc != 2) || (bench_load(argv[1]) < 0)) {
        return 2;
    }
    for (int i = 0; i < 4; i++) {
        dc.k[i] = (double)c.lqr.k_n_per_count[i] / ldexp(1.0, c.lqr.k_frac) / x_scale[i];
    }
    est_cfg_from(&c.est);
    dc.f_lim = c.lqr.force_limit_n / 65536.0;
    dc.v_max = c.valve.v_max_mv / 1000.0;
    dc.am = c.tdc.t_over_tau_m / 1073741824.0;
    dc.ae = c.tdc.t_over_tau_e / 1073741824.0;
    dc.g = c.tdc.g_mv_per_n / 65536.0 / 1000.0;
    dc.ct = c.tdc.ct_n_per_vcount / 65536.0 / 1e-4;
    dc.lead = c.tdc.piston_lead / 1073741824.0;
    dc.ph = c.tdc.phi_hat / 1073741824.0;
    dc.osc_thr = c.monitor.osc_du_thr_mv / 65536.0 / 1000.0;
    dc.osc_swing = c.monitor.osc_swing_mv / 65536.0 / 1000.0;
    dc.osc_trip = c.monitor.osc_trip / 1073741824.0;
    dc.osc_alpha = ldexp(1.0, -(int)c.monitor.osc_shift);
    dc.osc_window = c.monitor.osc_window;
    dc.osc_max = c.monitor.osc_max_level;
    d.pos_age = 255;
    d.neg_age = 255;
    /* same start as the core: passive until the qualification ends at step 20, then the
     * initial state of the contract from that step's sample */
    for (uint32_t k = 0U; k < 30U; k++) {
        (void)rx(&bench_in[k].chs, k * 1000U);
        (void)rx(&bench_in[k].act, k * 1000U);
        if (k == 20U) {
            /* the estimate of step 20 is made in its step(): the law starts from it there */
            d.active = -1;
        }
        (void)step(k * 1000U + 100U, tx);
    }
    CALLGRIND_DUMP_STATS_AT("setup");
    for (uint32_t k = 30U; k < (uint32_t)BENCH_STEPS; k++) {
        const uint32_t t = k * 1000U;
        CALLGRIND_TOGGLE_COLLECT;
        (void)rx(&bench_in[k].chs, t);
        (void)rx(&bench_in[k].act, t);
        const int n = step(t + 100U, tx);
        CALLGRIND_TOGGLE_COLLECT;
        CALLGRIND_DUMP_STATS;
        sum_mv += lround(d.ua * 1000.0) + n;
    }
    printf("bench_double: checksum %ld\n", sum_mv);
    return 0;
}
