/*
 * vector_runner.c - see vector_runner.h. Harness code: may use double for parsing the CSV (both
 * targets parse with a correctly rounded strtod and round with IEEE-754 double arithmetic, so
 * the integer CAN counts fed to the core are identical); the core itself sees only frames.
 */
#include <stdlib.h>
#include <string.h>
#include "vector_runner.h"
#include "ecu.h"
#include "crc8.h"
#include "ctl.h"
#include "ctl_config.h"
#include "est.h"
#include "est_config.h"
#include "sens.h"
#include "sens_config.h"
#include "suspension.h"

#define VR_LINE_MAX 512
#define VR_COLS 13          /* k, x_hat[4], F, r, u, then the readings: 3 chassis, 2 pressures */

typedef struct {
    uint32_t n;
    uint64_t sum;
    uint32_t max;
    uint32_t max_k;
} vr_stat_t;

typedef struct {
    ecu_t ecu;
    ecu_config_t cfg;
    uint16_t id_chs;
    uint16_t id_act;
    vr_stat_t t_all;       /* receive x2 + step, every step */
    vr_stat_t t_active;    /* same, steps in ACTIVE (LQR + TDC actually computed) */
    vr_stat_t t_step;      /* ecu_step alone, ACTIVE */
    vr_stat_t t_law;       /* bare control law: ctl_lqr + ctl_force_loop */
    ecu_tdc_state_t law;   /* the contract's control law alone, from k = 0 (as the golden model) */
    int law_started;
    uint32_t overhead;
    uint32_t gold_n;       /* ACTIVE steps compared with the golden r, u of the vector */
    int64_t gold_dr_max;   /* max |r - r_golden|, Q16.16 N */
    int64_t gold_du_max;   /* max |u - u_golden|, Q16.16 mV */
} vr_ctx_t;

static void stat_add(vr_stat_t *s, uint32_t v, uint32_t k)
{
    s->n++;
    s->sum += v;
    if (v > s->max) {
        s->max = v;
        s->max_k = k;
    }
}

static uint32_t clk_now(const vr_timing_t *t)
{
    return ((t != NULL) && (t->clock != NULL)) ? t->clock() : 0U;
}

static uint32_t clk_delta(const vr_timing_t *t, uint32_t a, uint32_t b, uint32_t overhead)
{
    uint32_t d = 0U;
    if ((t != NULL) && (t->clock != NULL)) {
        d = (t->clock_down != 0) ? ((a - b) & t->clock_mask) : ((b - a) & t->clock_mask);
        d = (d > overhead) ? (d - overhead) : 0U;
    }
    return d;
}

static int ctx_init(vr_ctx_t *c, int open_loop, FILE *out, const vr_timing_t *t)
{
    static const ecu_config_t base = CTL_CONFIG_INIT;
    memset(c, 0, sizeof(*c));
    c->cfg = base;
    if (open_loop >= 0) {
        c->cfg.valve.mode = (uint8_t)((open_loop != 0) ? ECU_MODE_OPEN_LOOP : ECU_MODE_TDC);
    }
    const ecu_status_t st = ecu_init(&c->ecu, &c->cfg);
    uint8_t rows = 0U;
    const ecu_rx_policy_t *tab = ecu_rx_table(&rows);
    c->id_chs = (uint16_t)tab[ECU_RX_CHASSIS].data_id;
    c->id_act = (uint16_t)tab[ECU_RX_ACTUATOR].data_id;
    if ((t != NULL) && (t->clock != NULL)) {
        const uint32_t a = t->clock();
        const uint32_t b = t->clock();
        c->overhead = clk_delta(t, a, b, 0U);
    }
    fprintf(out, "# config params=%s mode=%u init=%d\n", CTL_PARAMS_NAME, (unsigned)c->cfg.valve.mode, (int)st);
    return (st == ECU_OK) ? 0 : 1;
}

/* y = { body accel, wheel accel, travel } in the parts' counts */
static void make_chassis(uint16_t data_id, ecu_frame_t *f, uint8_t counter, const int16_t y[3])
{
    struct suspension_plant_chassis_t m;
    (void)suspension_plant_chassis_init(&m);
    m.chs_counter = (uint8_t)(counter & 0xFU);
    m.chs_body_accel = y[0];
    m.chs_wheel_accel = y[1];
    m.chs_travel = y[2];
    f->id = SUSPENSION_PLANT_CHASSIS_FRAME_ID;
    f->dlc = SUSPENSION_PLANT_CHASSIS_LENGTH;
    (void)suspension_plant_chassis_pack(f->data, &m, sizeof(f->data));
    f->data[0] = ecu_crc8_e2e(data_id, &f->data[1], (uint8_t)(f->dlc - 1U));
}

static void make_actuator(uint16_t data_id, ecu_frame_t *f, uint8_t counter, uint16_t p_a, uint16_t p_b)
{
    struct suspension_plant_actuator_t m;
    (void)suspension_plant_actuator_init(&m);
    m.act_counter = (uint8_t)(counter & 0xFU);
    m.act_pressure_a = p_a;
    m.act_pressure_b = p_b;
    f->id = SUSPENSION_PLANT_ACTUATOR_FRAME_ID;
    f->dlc = SUSPENSION_PLANT_ACTUATOR_LENGTH;
    (void)suspension_plant_actuator_pack(f->data, &m, sizeof(f->data));
    f->data[0] = ecu_crc8_e2e(data_id, &f->data[1], (uint8_t)(f->dlc - 1U));
}

/* One step: the frames given (NULL = not sent this period), then ecu_step; print everything. */
static void run_step(vr_ctx_t *c, uint32_t k, const ecu_frame_t *chs, const ecu_frame_t *act,
                     FILE *out, const vr_timing_t *t)
{
    const uint32_t now = 1000U * k;
    ecu_frame_t tx[ECU_TX_MAX];
    const int was_active = (ecu_state(&c->ecu) == (uint8_t)ECU_STATE_ACTIVE);
    const uint32_t t0 = clk_now(t);
    int r1 = -1;
    int r2 = -1;
    if (chs != NULL) {
        r1 = (int)ecu_receive(&c->ecu, chs, now);
    }
    if (act != NULL) {
        r2 = (int)ecu_receive(&c->ecu, act, now);
    }
    const uint32_t t1 = clk_now(t);
    const uint8_t n = ecu_step(&c->ecu, now, tx, (uint8_t)ECU_TX_MAX);
    const uint32_t t2 = clk_now(t);
    if ((t != NULL) && (t->clock != NULL)) {
        const uint32_t all = clk_delta(t, t0, t2, 2U * c->overhead);
        stat_add(&c->t_all, all, k);
        if (was_active && (ecu_state(&c->ecu) == (uint8_t)ECU_STATE_ACTIVE)) {
            stat_add(&c->t_active, all, k);
            stat_add(&c->t_step, clk_delta(t, t1, t2, c->overhead), k);
        }
    }
    fprintf(out, "%lu,%d,%d,%u,%ld,%ld,%d,%u", (unsigned long)k, r1, r2, (unsigned)ecu_state(&c->ecu),
            (long)ecu_force_ref_q16_n(&c->ecu), (long)ecu_valve_q16_mv(&c->ecu),
            (int)ecu_valve_mv(&c->ecu), (unsigned)ecu_fault_flags(&c->ecu));
    for (uint8_t i = 0U; i < n; i++) {
        fprintf(out, ",%03lx:", (unsigned long)tx[i].id);
        for (uint8_t j = 0U; j < tx[i].dlc; j++) {
            fprintf(out, "%02x", (unsigned)tx[i].data[j]);
        }
    }
}

static void print_stat(FILE *out, const char *name, const vr_stat_t *s)
{
    if (s->n > 0U) {
        fprintf(out, "#t %s n=%lu sum=%llu mean=%lu max=%lu at_k=%lu (SysTick ticks)\n", name, (unsigned long)s->n, (unsigned long long)s->sum,
                (unsigned long)(s->sum / s->n), (unsigned long)s->max, (unsigned long)s->max_k);
    }
}

static void finish(vr_ctx_t *c, FILE *out, const vr_timing_t *t)
{
    if ((t != NULL) && (t->clock != NULL)) {
        fprintf(out, "#t overhead=%lu\n", (unsigned long)c->overhead);
        print_stat(out, "rx2+step", &c->t_all);
        print_stat(out, "rx2+step_active", &c->t_active);
        print_stat(out, "step_active", &c->t_step);
        print_stat(out, "law", &c->t_law);
    }
}

static int64_t to_q16(const char *s, double unit)
{
    const double q = strtod(s, NULL) * unit * 65536.0;
    return (int64_t)((q >= 0.0) ? (q + 0.5) : (q - 0.5));
}

/* The bare control law (docs/control-law.md steps 1-6, state from k = 0 like the golden model):
 * printed as two more columns and compared with the vector's r, u. */
static void law_step(vr_ctx_t *c, uint32_t k, const int16_t xc[3], int16_t x4, int16_t fc,
                     const char *r_s, const char *u_s, FILE *out, const vr_timing_t *t)
{
    const int16_t x[4] = { xc[0], xc[1], xc[2], x4 };
    bool sat = false;
    const uint32_t t0 = clk_now(t);
    const int32_t vrel = ctl_vrel(x[1], x[3]);
    if (c->law_started == 0) {
        ctl_init(&c->law, fc, vrel, 0);
        c->law_started = 1;
    }
    const q16_16_t r = ctl_lqr(&c->cfg, x, &sat);
    const q16_16_t u = ctl_force_loop(&c->cfg, &c->law, r, fc, vrel, &sat);
    const uint32_t t1 = clk_now(t);
    if ((t != NULL) && (t->clock != NULL)) {
        stat_add(&c->t_law, clk_delta(t, t0, t1, c->overhead), k);
    }
    fprintf(out, ",L%ld,%ld", (long)r, (long)u);
    {
        int64_t dr = (int64_t)r - to_q16(r_s, 1.0);
        int64_t du = (int64_t)u - to_q16(u_s, 1000.0);
        dr = (dr < 0) ? -dr : dr;
        du = (du < 0) ? -du : du;
        c->gold_dr_max = (dr > c->gold_dr_max) ? dr : c->gold_dr_max;
        c->gold_du_max = (du > c->gold_du_max) ? du : c->gold_du_max;
        c->gold_n++;
    }
}

static int16_t to_counts(const char *s, double scale, int *ok)
{
    char *end = NULL;
    const double v = strtod(s, &end);
    if ((end == s) || (end == NULL)) {
        *ok = 0;
    }
    const double q = v / scale;
    double r = (q >= 0.0) ? (q + 0.5) : (q - 0.5);
    if (r > 32767.0) {
        r = 32767.0;
    } else if (r < -32768.0) {
        r = -32768.0;
    } else {
        /* in range */
    }
    return (int16_t)(long)r;   /* truncation toward zero of q +/- 0.5: round half away */
}

int vr_run_csv(const char *path, FILE *out, const vr_timing_t *timing)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(out, "# cannot open %s\n", path);
        return 2;
    }
    char line[VR_LINE_MAX];
    int open_loop = -1;
    int rc = 0;
    int started = 0;
    static vr_ctx_t s_ctx;
    vr_ctx_t *c = &s_ctx;
    const char *base = strrchr(path, '/');
    fprintf(out, "# vector %s\n", (base != NULL) ? (base + 1) : path);
    uint32_t rows = 0U;
    while (fgets(line, (int)sizeof(line), f) != NULL) {
        if (line[0] == '#') {
            if (strstr(line, "mode=open_loop") != NULL) {
                open_loop = 1;
            } else if (strstr(line, "mode=tdc") != NULL) {
                open_loop = 0;
            } else {
                /* other comment */
            }
            continue;
        }
        if ((line[0] == 'k') || (line[0] == '\n') || (line[0] == '\r')) {
            continue;                          /* header */
        }
        if (!started) {
            rc = ctx_init(c, open_loop, out, timing);
            started = 1;
            if (rc != 0) {
                break;
            }
        }
        char *fld[VR_COLS];
        int nf = 0;
        char *p = line;
        while ((nf < VR_COLS) && (p != NULL)) {
            fld[nf] = p;
            nf++;
            p = strchr(p, ',');
            if (p != NULL) {
                *p = '\0';
                p++;
            }
        }
        if (nf < VR_COLS) {                    /* the ECU path needs the readings */
            fprintf(out, "# bad row %lu\n", (unsigned long)rows);
            rc = 4;
            break;
        }
        int ok = 1;
        const long k = strtol(fld[0], NULL, 10);
        const int16_t xc[3] = { to_counts(fld[1], 1e-5, &ok), to_counts(fld[2], 1e-4, &ok),
                                to_counts(fld[3], 1e-6, &ok) };
        const int16_t x4 = to_counts(fld[4], 2e-4, &ok);
        const int16_t fc = to_counts(fld[5], 1.0, &ok);
        if (!ok || (k < 0)) {
            fprintf(out, "# bad number in row %lu\n", (unsigned long)rows);
            rc = 4;
            break;
        }
        const int16_t y[3] = { to_counts(fld[8], 1.0, &ok), to_counts(fld[9], 1.0, &ok), to_counts(fld[10], 1.0, &ok) };
        const uint16_t p_a = (uint16_t)strtoul(fld[11], NULL, 10);
        const uint16_t p_b = (uint16_t)strtoul(fld[12], NULL, 10);
        if (!ok) {
            fprintf(out, "# bad reading in row %lu\n", (unsigned long)rows);
            rc = 4;
            break;
        }
        ecu_frame_t chs;
        ecu_frame_t act;
        make_chassis(c->id_chs, &chs, (uint8_t)((uint32_t)k & 0xFU), y);
        make_actuator(c->id_act, &act, (uint8_t)((uint32_t)k & 0xFU), p_a, p_b);
        run_step(c, (uint32_t)k, &chs, &act, out, timing);
        law_step(c, (uint32_t)k, xc, x4, fc, fld[6], fld[7], out, timing);
        fputc('\n', out);
        rows++;
    }
    if (started && (rc == 0)) {
        fprintf(out, "# golden vs control law (%lu steps): max |r - r_golden| = %lld/65536 N, max |u - u_golden| = %lld/65536 mV\n",
                (unsigned long)c->gold_n, (long long)c->gold_dr_max, (long long)c->gold_du_max);
        finish(c, out, timing);
    }
    fprintf(out, "# rows=%lu rc=%d\n", (unsigned long)rows, rc);
    fclose(f);
    return rc;
}

static const sens_config_t sens_cfg = SENS_CONFIG_INIT;

/* Triangle wave in [-amp, amp] with the given period, integer only. */
static int16_t tri(uint32_t k, uint32_t period, int32_t amp)
{
    const uint32_t ph = k % period;
    const int32_t half = (int32_t)(period / 2U);
    const int32_t p = (int32_t)ph;
    const int32_t v = (p < half) ? (-amp + ((2 * amp * p) / half)) : (amp - ((2 * amp * (p - half)) / half));
    return (int16_t)v;
}

int vr_synthetic_frames(uint32_t k, ecu_frame_t *chs, ecu_frame_t *act)
{
    uint8_t rows = 0U;
    const ecu_rx_policy_t *tab = ecu_rx_table(&rows);
    const int32_t big = ((k >= 2500U) && (k < 2700U)) ? 3 : 1;       /* saturation episode */
    /* readings: body, wheel accel, travel (the saturation episode drives them to the rails), and
     * the pressures of a symmetric valve about half the supply (pA + pB = Ps, the sensor monitor's
     * pressure-sum check: sens_config.h psum_lo..psum_hi) */
    const int16_t y[3] = { tri(k, 400U, 2500 * big), tri(k + 100U, 250U, 600 * big),
                           tri(k, 90U, 500 * big) };
    const int32_t psum = (sens_cfg.psum_lo + sens_cfg.psum_hi) / 2;
    const uint16_t p_a = (uint16_t)((psum / 2) + tri(k, 150U, 600));
    const uint16_t p_b = (uint16_t)(psum - (int32_t)p_a);
    uint8_t ctr = (uint8_t)(k & 0xFU);
    if ((k >= 2000U) && (k < 2003U)) {
        ctr = (uint8_t)((k + 7U) & 0xFU);                             /* counter jump */
    }
    make_chassis((uint16_t)tab[ECU_RX_CHASSIS].data_id, chs, ctr, y);
    make_actuator((uint16_t)tab[ECU_RX_ACTUATOR].data_id, act, (uint8_t)(k & 0xFU), p_a, p_b);
    if ((k % 997U) == 500U) {
        chs->data[0] ^= 0x5AU;                                         /* bad CRC */
    }
    return ((k >= 1500U) && (k < 1560U)) ? 0 : 1;                      /* dropout -> fail-safe */
}

int vr_run_synthetic(FILE *out, const vr_timing_t *timing)
{
    static vr_ctx_t c;
    int rc = ctx_init(&c, -1, out, timing);
    fprintf(out, "# vector synthetic (integer scenario)\n");
    const uint32_t steps = 4000U;
    for (uint32_t k = 0U; (k < steps) && (rc == 0); k++) {
        ecu_frame_t chs;
        ecu_frame_t act;
        const int send_act = vr_synthetic_frames(k, &chs, &act);
        run_step(&c, k, &chs, (send_act != 0) ? &act : NULL, out, timing);
        fputc('\n', out);
    }
    finish(&c, out, timing);
    fprintf(out, "# rows=%lu rc=%d\n", (unsigned long)steps, rc);
    return rc;
}

/* One row of an estimator vector: k, 5 input counts, then the golden status, x_hat[4], z+[8]. */
#define VR_EST_COLS (19)
/* One row of a sensor-monitor vector: k, 5 reading counts (est_meas_t's 3, pA, pB), b_s, b_u, then
 * the golden status, faulty mask, why[5]. */
#define VR_SENS_COLS (15)
#define VR_CHECK_COLS_MAX VR_EST_COLS

static int parse_ints(char *line, long long v[], int n)
{
    char *p = line;
    int i = 0;
    while ((i < n) && (p != NULL)) {
        char *end = NULL;
        v[i] = strtoll(p, &end, 10);
        if (end == p) {
            break;
        }
        i++;
        p = (*end == ',') ? (end + 1) : NULL;
    }
    return i;
}

/* A unit checked row by row against its golden model's vector (est, sens): `row` steps the unit
 * on one row v[] (timing the step alone: *t0, *t1), prints k and its outputs, and returns how
 * many of them differ from the row's golden values. */
typedef struct {
    const char *name;          /* in the header, summary and timing lines */
    const char *params;        /* the parameter set its configuration was generated for */
    int cols;                  /* values a row holds */
    int (*init)(void);         /* fresh state; its status goes into the header */
    uint32_t (*row)(const long long v[], FILE *out, const vr_timing_t *timing, uint32_t *t0, uint32_t *t1);
} vr_check_t;

static int run_check_csv(const vr_check_t *u, const char *path, FILE *out, const vr_timing_t *timing)
{
    vr_stat_t t_step;
    memset(&t_step, 0, sizeof(t_step));
    uint32_t overhead = 0U;
    if ((timing != NULL) && (timing->clock != NULL)) {
        const uint32_t a = timing->clock();
        const uint32_t b = timing->clock();
        overhead = clk_delta(timing, a, b, 0U);
    }
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(out, "# cannot open %s\n", path);
        return 2;
    }
    const char *base = strrchr(path, '/');
    fprintf(out, "# %s vector %s params=%s init=%d\n", u->name, (base != NULL) ? (base + 1) : path, u->params,
            u->init());
    char line[VR_LINE_MAX];
    uint32_t rows = 0U;
    uint32_t diff = 0U;
    int rc = 0;
    while (fgets(line, (int)sizeof(line), f) != NULL) {
        if ((line[0] == '#') || (line[0] == 'k') || (line[0] == '\n')) {
            continue;
        }
        long long v[VR_CHECK_COLS_MAX];
        if (parse_ints(line, v, u->cols) != u->cols) {
            fprintf(out, "# bad row %lu\n", (unsigned long)rows);
            rc = 4;
            break;
        }
        uint32_t t0 = 0U;
        uint32_t t1 = 0U;
        diff += u->row(v, out, timing, &t0, &t1);
        if ((timing != NULL) && (timing->clock != NULL)) {
            stat_add(&t_step, clk_delta(timing, t0, t1, overhead), (uint32_t)v[0]);
        }
        fputc('\n', out);
        rows++;
    }
    fclose(f);
    fprintf(out, "# %s vs golden model (%lu steps): %lu values differ\n", u->name, (unsigned long)rows,
            (unsigned long)diff);
    if ((timing != NULL) && (timing->clock != NULL)) {
        print_stat(out, u->name, &t_step);
    }
    fprintf(out, "# rows=%lu rc=%d\n", (unsigned long)rows, rc);
    return ((rc == 0) && (diff == 0U) && (rows > 0U)) ? 0 : 1;
}

static const est_config_t est_cfg = EST_CONFIG_INIT;
static est_state_t est_s;

static int est_check_init(void)
{
    return (int)est_init(&est_cfg, &est_s);
}

static uint32_t est_check_row(const long long v[], FILE *out, const vr_timing_t *timing, uint32_t *t0, uint32_t *t1)
{
    const est_meas_t y = { (int16_t)v[1], (int16_t)v[2], (int16_t)v[3] };
    int16_t x[EST_NX];
    *t0 = clk_now(timing);
    const q16_16_t fn = est_force_n(&est_cfg, (uint16_t)v[4], (uint16_t)v[5]);
    const est_status_t st = est_step(&est_cfg, &est_s, &y, fn, fn, x);
    *t1 = clk_now(timing);
    uint32_t diff = 0U;
    fprintf(out, "%lld,%d", v[0], (int)st);
    diff += ((long long)st != v[6]) ? 1U : 0U;
    for (uint8_t i = 0U; i < EST_NX; i++) {
        fprintf(out, ",%d", (int)x[i]);
        diff += ((long long)x[i] != v[7U + i]) ? 1U : 0U;
    }
    for (uint8_t i = 0U; i < EST_NZ; i++) {
        fprintf(out, ",%ld", (long)est_s.post[i]);
        diff += ((long long)est_s.post[i] != v[11U + i]) ? 1U : 0U;
    }
    return diff;
}

static sens_state_t sens_s;
static est_state_t sens_est;   /* only the bias estimates b_s, b_u: the vector's */

static int sens_check_init(void)
{
    memset(&sens_est, 0, sizeof(sens_est));
    return (int)sens_init(&sens_cfg, &sens_s);
}

static uint32_t sens_check_row(const long long v[], FILE *out, const vr_timing_t *timing, uint32_t *t0, uint32_t *t1)
{
    const est_meas_t y = { (int16_t)v[1], (int16_t)v[2], (int16_t)v[3] };
    sens_est.post[EST_Z_BS] = (q16_16_t)v[6];
    sens_est.post[EST_Z_BS + 1U] = (q16_16_t)v[7];
    uint8_t mask = 0U;
    const sens_press_t p = { (uint16_t)v[4], (uint16_t)v[5], true };
    *t0 = clk_now(timing);
    const sens_status_t st = sens_step(&sens_cfg, &sens_s, &y, &p, &sens_est, &mask);
    *t1 = clk_now(timing);
    uint32_t diff = 0U;
    fprintf(out, "%lld,%d,%u", v[0], (int)st, (unsigned)mask);
    diff += ((long long)st != v[8]) ? 1U : 0U;
    diff += ((long long)mask != v[9]) ? 1U : 0U;
    for (uint8_t i = 0U; i < SENS_NCH; i++) {
        fprintf(out, ",%u", (unsigned)sens_s.why[i]);
        diff += ((long long)sens_s.why[i] != v[10U + i]) ? 1U : 0U;
    }
    return diff;
}

int vr_run_est_csv(const char *path, FILE *out, const vr_timing_t *timing)
{
    static const vr_check_t est = { "est", EST_PARAMS_NAME, VR_EST_COLS, est_check_init, est_check_row };
    return run_check_csv(&est, path, out, timing);
}

int vr_run_sens_csv(const char *path, FILE *out, const vr_timing_t *timing)
{
    static const vr_check_t sens = { "sens", SENS_PARAMS_NAME, VR_SENS_COLS, sens_check_init, sens_check_row };
    return run_check_csv(&sens, path, out, timing);
}
