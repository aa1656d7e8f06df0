/*
 * vecu.c - virtual ECU: the firmware core (firmware/core, API in ecu.h) on a SocketCAN raw socket.
 *
 *   vecu [-i IFACE] [--lockstep | --realtime [--free-run] [--grace-us N] [--duration S]]
 *        [--mode tdc|open_loop] [--stats FILE] [--rt-prio N] [--auth-key FILE] [-q]
 *
 * Lockstep (default): the rig's plant sends the sensor frames of sample k, then RIG_Tick(k); the
 *   ECU runs ecu_step() when the tick arrives and sends ECU_ValveCmd (+ ECU_Status every 10th
 *   step). The core's time is the lockstep clock of tick.h (ecu_tick_clock), monotonic by
 *   construction: k ms while the ticks run forward; a tick that repeats or goes back (plant
 *   restart, forged RIG_Tick) advances it by one period and is reported (ecu_clock_fault,
 *   ST_FltTickBack). Frames between ticks are stamped with the time of the coming step. A tick's
 *   step runs when the socket is drained or a sensor frame follows it, so RIG_Ticks queued back
 *   to back (a flood of forged ones) are one step (ticks_coalesced): the ECU answers at most one
 *   command per drain of them and never works off a backlog of forged ticks after a flood.
 * Real-time: a 1 kHz schedule from a timerfd on CLOCK_MONOTONIC. By default the schedule is
 *   synchronised to the sensor stream: the step runs as soon as both sensor frames of a new
 *   sample are in, and the timerfd (re-armed to last step + 1 ms + grace) runs it anyway when
 *   data is late, so the ECU never stops stepping. --free-run: a plain periodic 1 ms timerfd.
 *   A step is "missed" when the timerfd reports more than one expiry or wakes later than
 *   deadline + 200 us. No two steps are ever closer than VECU_MIN_STEP_US, whatever ran them:
 *   a sample completed sooner after the previous step (a sender faster than 1 kHz, or late data
 *   just after a fallback timerfd step) waits for the timerfd, re-armed at the minimum; and
 *   rt_step, the one entry of every real-time step, holds back any other (a free-running timer
 *   that woke late and then on time) until the minimum has passed.
 *
 * Socket: kernel receive filters from the core's RX table (exact 11-bit IDs, data frames only;
 * RIG_Tick added in lockstep), CAN error frames for controller health (CAN_RAW_ERR_FILTER: only
 * the classes asked for, and only reports of the kernel: an error frame another socket wrote,
 * MSG_DONTROUTE on recvmsg, is counted as forged and ignored), SO_RXQ_OVFL drop
 * counting (reported in ST_RxOverflow and the summary), every read checked for size (CAN_MTU)
 * and flags before the core sees it. Non-blocking socket: a full TX queue drops the frame and
 * counts it, it never blocks. SIGINT/SIGTERM: clean exit with a summary (stderr, --stats JSON).
 *
 * --auth-key FILE: the aggregated MAC (firmware/core/auth.h, docs/firmware-core.md "SecOC") with
 *   the 8-byte key in FILE (16 hex digits; the rig's test key is plant_sim/hil/secoc_test.key; a
 *   deployment's key lives in a secure element). PLANT_Auth joins the kernel filters; every frame
 *   the core accepted goes to the verifier, each PLANT_Auth is checked when it arrives, and while
 *   the verifier is blocked ecu_auth_fault() runs before every step (ST_FltAuth, strut passive,
 *   ramp to 0 V). After the step that follows a PLANT_Auth (not a replay) the ECU sends ECU_Auth,
 *   its tag over its ECU_ValveCmd frames since the last one. All of it outside ecu_step.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <getopt.h>
#include <fcntl.h>
#include <inttypes.h>
#include <net/if.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/signalfd.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>

#include "ecu.h"
#include "auth_link.h"
#include "ctl_config.h"
#include "suspension_flags.h"
#include "tick.h"
#include "vecu_frame.h"
#include "port_args.h"

#ifndef SO_RXQ_OVFL
#define SO_RXQ_OVFL 40
#endif

#define PRE_TICK_BUF 64U
#define VECU_MIN_STEP_US (ECU_STEP_PERIOD_US / 2U)   /* real time: never two sample steps closer: the core flags closer ones early */

typedef struct {
    uint64_t rx_frames, rx_result[8], raw_reject[6], rx_tick, rx_err_frames, rx_err_forged;
    uint64_t pre_tick_dropped, ticks_coalesced;
    uint64_t steps, tx_frames, tx_errors, tx_status;
    uint64_t missed_deadlines, timer_steps, sync_steps, tick_gaps, tick_backwards, early_deferred;
    uint64_t early_steps, early_waits, min_step_gap_us;
    uint32_t rxq_ovfl_drops;
    int64_t max_late_us;
    uint64_t state_changes;
    uint64_t auth_ok, auth_unverified, auth_fail, auth_replay, auth_missing, auth_sent, auth_blocked_steps;
} stats_t;

static const char *rx_names[8] = {"accepted", "ignored", "bad_dlc", "bad_crc", "bad_counter",
                                  "implausible", "sensor_fault", "null"};
static const char *raw_names[6] = {"ok", "bad_size", "extended", "rtr", "error_frame", "dlc_gt_8"};
static const char *const state_names[SUSPENSION_ST_STATE_COUNT] = SUSPENSION_ST_STATE_NAMES;
static const char *const mode_names[SUSPENSION_ST_LOOP_MODE_COUNT] = SUSPENSION_ST_LOOP_MODE_NAMES;

/* A DBC value-table name, "?" outside the table. */
static const char *table_name(const char *const *names, uint32_t count, uint32_t value)
{
    return (value < count) ? names[value] : "?";
}

static ecu_t ecu;
static ecu_config_t cfg = CTL_CONFIG_INIT;
static stats_t st;
static int quiet;
/* the aggregated MAC (--auth-key): off without a key */
static int auth_on;
static uint8_t auth_key[MAC_KEY_BYTES];
static auth_link_t auth;            /* verifier, generator, the PLANT_Auth to answer */

static uint64_t mono_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000ULL + (uint64_t)ts.tv_nsec / 1000ULL;
}

static void usage(const char *p)
{
    fprintf(stderr,
            "usage: %s [-i IFACE] [--lockstep | --realtime [--free-run] [--grace-us N] "
            "[--duration S]] [--mode tdc|open_loop] [--stats FILE] [--rt-prio N] [--auth-key FILE] [-q]\n", p);
}

static int open_can(const char *ifname, int lockstep)
{
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        perror("vecu: socket(PF_CAN)");
        return -1;
    }
    unsigned int ifindex = if_nametoindex(ifname);
    if (ifindex == 0U) {
        fprintf(stderr, "vecu: no CAN interface '%s' (%s)\n", ifname, strerror(errno));
        close(s);
        return -1;
    }
    /* Kernel acceptance filters: the core's RX table (default-deny), data frames, 11-bit only. */
    uint8_t rows = 0;
    const ecu_rx_policy_t *tab = ecu_rx_table(&rows);
    struct can_filter flt[ECU_RX_ROWS + 2U];
    unsigned n = 0;
    for (uint8_t i = 0; i < rows && n < ECU_RX_ROWS; i++) {
        flt[n].can_id = tab[i].id & CAN_SFF_MASK;
        flt[n].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
        n++;
    }
    if (auth_on) {
        flt[n].can_id = SUSPENSION_PLANT_AUTH_FRAME_ID;
        flt[n].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
        n++;
    }
    if (lockstep) {
        flt[n].can_id = VECU_RIG_TICK_ID;
        flt[n].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
        n++;
    }
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, flt, (socklen_t)(n * sizeof flt[0])) < 0) {
        perror("vecu: CAN_RAW_FILTER");
        close(s);
        return -1;
    }
    can_err_mask_t em = VECU_ERR_MASK;
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &em, sizeof em) < 0) {
        perror("vecu: CAN_RAW_ERR_FILTER (controller health unavailable)");
    }
    int one = 1;
    if (setsockopt(s, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one) < 0) {
        perror("vecu: SO_RXQ_OVFL (drop counting unavailable)");
    }
    int rcvbuf = 1 << 18;
    (void)setsockopt(s, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)ifindex;
    if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        perror("vecu: bind");
        close(s);
        return -1;
    }
    (void)fcntl(s, F_SETFL, fcntl(s, F_GETFL) | O_NONBLOCK);
    if (!quiet) {
        fprintf(stderr, "vecu: %s: filters", ifname);
        for (unsigned i = 0; i < n; i++) {
            fprintf(stderr, " %03X", flt[i].can_id);
        }
        fprintf(stderr, " (+ controller error frames), SO_RXQ_OVFL on\n");
    }
    return s;
}

static void send_frames(int s, const ecu_frame_t *tx, uint8_t n)
{
    for (uint8_t i = 0; i < n; i++) {
        struct can_frame cf;
        memset(&cf, 0, sizeof cf);
        cf.can_id = tx[i].id & CAN_SFF_MASK;
        cf.can_dlc = tx[i].dlc <= CAN_MAX_DLEN ? tx[i].dlc : CAN_MAX_DLEN;
        memcpy(cf.data, tx[i].data, cf.can_dlc);
        ssize_t w = write(s, &cf, sizeof cf);
        if (w != (ssize_t)sizeof cf) {
            st.tx_errors++;
        } else {
            st.tx_frames++;
        }
    }
}

static ecu_can_health_t health;
static int health_dirty;

static const char *const auth_names[] = {"ok", "unverified", "FAILED", "REPLAY", "MISSING"};

/* A state change of the verifier (blocked or not), logged once per change with its cause. */
static void auth_note(uint32_t now_us, int was_blocked, auth_result_t r)
{
    const int blocked = auth_rx_blocked(&auth.rx) ? 1 : 0;
    if (!quiet && blocked != was_blocked && (unsigned)r < sizeof auth_names / sizeof auth_names[0]) {
        fprintf(stderr, "vecu: t=%" PRIu32 " us auth %s: %s\n", now_us, auth_names[r],
                blocked ? "the inputs void until a window verifies (ST_FltAuth)" : "verified again");
    }
}

/* One received frame: a PLANT_Auth to the verifier, any other frame to the core and, if the core
 * accepted it, to the verifier's window (auth_link.h). Outside ecu_step. */
static void vecu_rx(const ecu_frame_t *f, uint32_t now_us)
{
    if (!auth_on) {
        st.rx_result[(unsigned)ecu_receive(&ecu, f, now_us) & 7U]++;
        return;
    }
    const int was_blocked = auth_rx_blocked(&auth.rx) ? 1 : 0;
    ecu_rx_result_t r = ECU_RX_NULL;
    const auth_result_t v = auth_link_receive(&auth, &ecu, f, now_us, &r);
    if (f->id == SUSPENSION_PLANT_AUTH_FRAME_ID) {
        switch (v) {
        case AUTH_OK: st.auth_ok++; break;
        case AUTH_UNVERIFIED: st.auth_unverified++; break;
        case AUTH_FAIL: st.auth_fail++; break;
        case AUTH_REPLAY: st.auth_replay++; break;
        default: st.raw_reject[VECU_RAW_DLC]++; break;     /* a PLANT_Auth of another length */
        }
        auth_note(now_us, was_blocked, v);
        return;
    }
    st.rx_result[(unsigned)r & 7U]++;
    if (v == AUTH_MISSING) {
        st.auth_missing++;
        auth_note(now_us, was_blocked, AUTH_MISSING);
    }
}

static void do_step(int s, uint32_t now_us)
{
    ecu_frame_t tx[ECU_TX_MAX];
    uint8_t before = ecu_state(&ecu);
    if (health_dirty) {
        ecu_set_can_health(&ecu, &health);
    }
    if (auth_on && auth_link_before_step(&auth, &ecu)) {
        st.auth_blocked_steps++;
    }
    uint8_t n = ecu_step(&ecu, now_us, tx, ECU_TX_MAX);
    st.steps++;
    send_frames(s, tx, n);
    ecu_frame_t af;
    if (auth_on && auth_link_after_step(&auth, tx, n, &af)) {
        send_frames(s, &af, 1U);
        st.auth_sent++;
    }
    if (n >= 2U) {
        st.tx_status++;
        /* the overflow bit has been reported in this status frame: clear it for the next one */
        if (health.rx_overflow) {
            health.rx_overflow = false;
            health_dirty = 1;
        } else {
            health_dirty = 0;
        }
    }
    uint8_t after = ecu_state(&ecu);
    if (after != before) {
        st.state_changes++;
        if (!quiet) {
            fprintf(stderr, "vecu: t=%" PRIu32 " us state %s -> %s (faults 0x%08" PRIX32 ")\n", now_us,
                    table_name(state_names, SUSPENSION_ST_STATE_COUNT, before),
                    table_name(state_names, SUSPENSION_ST_STATE_COUNT, after), ecu_fault_flags(&ecu));
        }
    }
}

/* Real time: the previous step's CLOCK_MONOTONIC time (us); 0 before the first. */
static uint64_t rt_last_step;

/* Wait (absolute CLOCK_MONOTONIC) until at_us. */
static void sleep_until_us(uint64_t at_us)
{
    const struct timespec ts = { .tv_sec = (time_t)(at_us / 1000000ULL),
                                 .tv_nsec = (long)((at_us % 1000000ULL) * 1000ULL) };
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
    }
}

/* Every real-time step goes through here (sample, deferred, fallback and free-running timer
 * steps): one closer than VECU_MIN_STEP_US to the previous one waits until the minimum has passed
 * (early_waits; at most half a period), so the core never sees an early step from this port. The
 * callers defer early samples on the timerfd first; the wait is for what is left (a free-running
 * timer that woke late, then on time). Records the smallest interval and any step closer than
 * the minimum (early_steps: 0 by construction; the tests check it). Returns the step's time. */
static uint64_t rt_step(int s, uint64_t now)
{
    if (st.steps > 0U && now - rt_last_step < VECU_MIN_STEP_US) {
        st.early_waits++;
        sleep_until_us(rt_last_step + VECU_MIN_STEP_US);
        now = mono_us();
    }
    if (st.steps > 0U) {
        const uint64_t gap = now - rt_last_step;
        if (gap < st.min_step_gap_us || st.steps == 1U) {
            st.min_step_gap_us = gap;
        }
        if (gap < VECU_MIN_STEP_US) {
            st.early_steps++;
        }
    }
    rt_last_step = now;
    do_step(s, (uint32_t)now);
    return now;
}

/* Writes the summary JSON to f (opened before the run) and closes it unless it is stdout.
 * Returns 0, or -1 after a one-line error when a write or the close fails. */
static int write_stats(FILE *f, const char *path, const char *ifname, int lockstep, int free_run,
                       double wall_s)
{
    fprintf(f, "{\n  \"iface\": \"%s\",\n  \"mode\": \"%s\",\n  \"loop_mode\": \"%s\",\n", ifname,
            lockstep ? "lockstep" : (free_run ? "realtime-free-run" : "realtime-sync"),
            cfg.valve.mode == ECU_MODE_OPEN_LOOP ? "open_loop" : "tdc");
    fprintf(f, "  \"wall_s\": %.3f,\n  \"steps\": %" PRIu64 ",\n  \"ticks\": %" PRIu64 ",\n", wall_s,
            st.steps, st.rx_tick);
    fprintf(f, "  \"rx_frames\": %" PRIu64 ",\n", st.rx_frames);
    for (int i = 0; i < 7; i++) {
        fprintf(f, "  \"rx_%s\": %" PRIu64 ",\n", rx_names[i], st.rx_result[i]);
    }
    for (int i = 1; i < 6; i++) {
        fprintf(f, "  \"raw_%s\": %" PRIu64 ",\n", raw_names[i], st.raw_reject[i]);
    }
    const struct { const char *name; uint64_t value; } counters[] = {
        { "rx_error_frames", st.rx_err_frames }, { "rx_error_frames_forged", st.rx_err_forged },
        { "pre_tick_dropped", st.pre_tick_dropped }, { "ticks_coalesced", st.ticks_coalesced },
        { "early_deferred", st.early_deferred },
        { "rxq_ovfl_drops", st.rxq_ovfl_drops }, { "tx_frames", st.tx_frames },
        { "tx_errors", st.tx_errors }, { "tx_status", st.tx_status },
        { "missed_deadlines", st.missed_deadlines }, { "timer_steps", st.timer_steps },
        { "sync_steps", st.sync_steps }, { "tick_gaps", st.tick_gaps },
        { "tick_backwards", st.tick_backwards }, { "state_changes", st.state_changes },
        { "early_steps", st.early_steps }, { "early_waits", st.early_waits },
        { "min_step_gap_us", st.min_step_gap_us },
        { "auth", (uint64_t)auth_on }, { "auth_ok", st.auth_ok }, { "auth_unverified", st.auth_unverified },
        { "auth_fail", st.auth_fail }, { "auth_replay", st.auth_replay }, { "auth_missing", st.auth_missing },
        { "auth_sent", st.auth_sent }, { "auth_blocked_steps", st.auth_blocked_steps },
    };
    for (size_t i = 0; i < sizeof counters / sizeof counters[0]; i++) {
        fprintf(f, "  \"%s\": %" PRIu64 ",\n", counters[i].name, counters[i].value);
    }
    fprintf(f, "  \"max_late_us\": %" PRId64 ",\n  \"final_state\": \"%s\",\n", st.max_late_us,
            table_name(state_names, SUSPENSION_ST_STATE_COUNT, ecu_state(&ecu)));
    fprintf(f, "  \"final_fault_flags\": %" PRIu32 "\n}\n", ecu_fault_flags(&ecu));
    int rc = ferror(f) ? -1 : 0;
    if (f != stdout && fclose(f) != 0) {
        rc = -1;
    }
    if (rc != 0) {
        fprintf(stderr, "vecu: --stats %s: write failed (%s)\n", path, strerror(errno));
    }
    return rc;
}

static void arm_abs(int tfd, uint64_t at_us, uint64_t interval_us)
{
    struct itimerspec its;
    memset(&its, 0, sizeof its);
    its.it_value.tv_sec = (time_t)(at_us / 1000000ULL);
    its.it_value.tv_nsec = (long)((at_us % 1000000ULL) * 1000ULL);
    its.it_interval.tv_sec = (time_t)(interval_us / 1000000ULL);
    its.it_interval.tv_nsec = (long)((interval_us % 1000000ULL) * 1000ULL);
    (void)timerfd_settime(tfd, TFD_TIMER_ABSTIME, &its, NULL);
}

/* Longest drive --duration accepts: one day (the step clock is 32-bit microseconds). */
#define DURATION_MAX_S 86400.0
#define GRACE_MAX_US 900L

int main(int argc, char **argv)
{
    const char *ifname = "vcan0";
    const char *stats_path = NULL;
    int lockstep = 1, free_run = 0;
    long rt_prio = 0;
    long grace_us = 300;
    double duration_s = 0.0;
    const char *mode = NULL;
    enum { OPT_LOCKSTEP = 256, OPT_REALTIME, OPT_FREE_RUN, OPT_GRACE, OPT_DURATION, OPT_MODE,
           OPT_STATS, OPT_RT_PRIO, OPT_AUTH_KEY };
    static const struct option opts[] = {
        { "iface", required_argument, NULL, 'i' },
        { "lockstep", no_argument, NULL, OPT_LOCKSTEP },
        { "realtime", no_argument, NULL, OPT_REALTIME },
        { "free-run", no_argument, NULL, OPT_FREE_RUN },
        { "grace-us", required_argument, NULL, OPT_GRACE },
        { "duration", required_argument, NULL, OPT_DURATION },
        { "mode", required_argument, NULL, OPT_MODE },
        { "stats", required_argument, NULL, OPT_STATS },
        { "rt-prio", required_argument, NULL, OPT_RT_PRIO },
        { "auth-key", required_argument, NULL, OPT_AUTH_KEY },
        { "quiet", no_argument, NULL, 'q' },
        { "help", no_argument, NULL, 'h' },
        { NULL, 0, NULL, 0 },
    };
    int opt;
    int bad = 0;
    while ((opt = getopt_long(argc, argv, "i:qh", opts, NULL)) != -1) {
        switch (opt) {
        case 'i': ifname = optarg; break;
        case OPT_LOCKSTEP: lockstep = 1; break;
        case OPT_REALTIME: lockstep = 0; break;
        case OPT_FREE_RUN: free_run = 1; break;
        case OPT_GRACE: bad |= port_parse_long("vecu", "--grace-us", optarg, 0L, GRACE_MAX_US, &grace_us); break;
        case OPT_DURATION:
            bad |= port_parse_double("vecu", "--duration", optarg, 0.0, DURATION_MAX_S, &duration_s);
            break;
        case OPT_MODE: mode = optarg; break;
        case OPT_STATS: stats_path = optarg; break;
        case OPT_RT_PRIO: bad |= port_parse_long("vecu", "--rt-prio", optarg, 0L, 99L, &rt_prio); break;
        case OPT_AUTH_KEY:
            if (port_read_key("vecu", "--auth-key", optarg, auth_key, MAC_KEY_BYTES) == 0) {
                auth_on = 1;
            } else {
                bad = 1;
            }
            break;
        case 'q': quiet = 1; break;
        case 'h': usage(argv[0]); return 0;
        default: usage(argv[0]); return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "vecu: unexpected argument %s\n", argv[optind]);
        return 2;
    }
    if (bad != 0) {
        return 2;
    }
    if (strlen(ifname) >= IFNAMSIZ) {
        fprintf(stderr, "vecu: --iface %s: longer than %d characters\n", ifname, IFNAMSIZ - 1);
        return 2;
    }
    if (mode != NULL) {
        if (strcmp(mode, "tdc") == 0) {
            cfg.valve.mode = ECU_MODE_TDC;
        } else if (strcmp(mode, "open_loop") == 0) {
            cfg.valve.mode = ECU_MODE_OPEN_LOOP;
        } else {
            fprintf(stderr, "vecu: --mode %s: expected tdc or open_loop\n", mode);
            return 2;
        }
    }
    /* --stats is opened before anything starts: an unwritable path is an error now, not after
     * the run (a failed write at the end is a non-zero exit too) */
    FILE *stats_file = NULL;
    if (stats_path != NULL) {
        stats_file = fopen(stats_path, "w");
        if (stats_file == NULL) {
            fprintf(stderr, "vecu: --stats %s: cannot be written (%s)\n", stats_path, strerror(errno));
            return 2;
        }
    }
    ecu_status_t es = ecu_init(&ecu, &cfg);
    if (es != ECU_OK) {
        /* ecu.h: keep the valve at 0 V and do not step. The ECU stays silent on the bus; the
         * plant reports a silent ECU and drives passively. */
        fprintf(stderr, "vecu: ecu_init rejected the configuration (status %d, field 0x%04X: "
                        "ecu_cfg_field_t in ecu.h); valve held at 0 V, not stepping; exiting\n",
                (int)es, (unsigned)ecu_config_check(&cfg));
        return 3;
    }
    if (auth_on) {
        auth_link_init(&auth, auth_key);
    }

    sigset_t mask;
    sigemptyset(&mask);
    sigaddset(&mask, SIGINT);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGHUP);
    sigprocmask(SIG_BLOCK, &mask, NULL);
    int sfd = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
    signal(SIGPIPE, SIG_IGN);

    int s = open_can(ifname, lockstep);
    if (s < 0) {
        return 1;
    }
    if (rt_prio > 0) {
        struct sched_param sp = {.sched_priority = (int)rt_prio};
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
            fprintf(stderr, "vecu: SCHED_FIFO %d not granted (%s); running SCHED_OTHER\n", (int)rt_prio,
                    strerror(errno));
        }
        (void)mlockall(MCL_CURRENT | MCL_FUTURE);
    }

    int tfd = -1;
    const uint64_t t_start = mono_us();
    uint64_t next_deadline = 0;
    if (!lockstep) {
        tfd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
        if (tfd < 0) {
            perror("vecu: timerfd_create");
            return 1;
        }
        next_deadline = t_start + 1000U;
        arm_abs(tfd, next_deadline, free_run ? 1000U : 0U);
    }
    if (!quiet) {
        fprintf(stderr, "vecu: running %s, loop mode %s\n",
                lockstep ? "lockstep (a step per RIG_Tick)"
                         : (free_run ? "real-time, free-running 1 kHz timerfd"
                                     : "real-time, 1 kHz timerfd synchronised to sensor frames"),
                table_name(mode_names, SUSPENSION_ST_LOOP_MODE_COUNT, cfg.valve.mode));
    }

    /* lockstep clock (tick.h): monotonic, never the tick index alone */
    ecu_tick_clock_t clk;
    ecu_tick_clock_init(&clk);
    int deferred = 0;              /* real time: an early sample waits for the timer's step */
    ecu_frame_t pre[PRE_TICK_BUF];
    unsigned npre = 0;
    /* lockstep: a RIG_Tick's step waits until the socket is drained or a sensor frame follows, so
     * ticks queued back to back (a flood of forged ones, or a backlog) are one step, and the ECU
     * never answers a queue of them after the flood (each still goes through the tick clock) */
    int tick_pending = 0;
    uint32_t tick_now = 0;
    unsigned rows_seen = 0;   /* real-time sync: bit per RX row seen since the last step */

    int running = 1;
    while (running) {
        struct pollfd pfd[3] = {{.fd = s, .events = POLLIN},
                                {.fd = sfd, .events = POLLIN},
                                {.fd = tfd, .events = POLLIN}};
        int timeout_ms = -1;
        if (duration_s > 0.0) {
            uint64_t end = t_start + (uint64_t)(duration_s * 1e6);
            uint64_t now = mono_us();
            if (now >= end) {
                break;
            }
            timeout_ms = (int)((end - now) / 1000U) + 1;
        }
        int pr = poll(pfd, tfd >= 0 ? 3 : 2, timeout_ms);
        if (pr < 0) {
            if (errno == EINTR) {
                continue;
            }
            perror("vecu: poll");
            break;
        }
        if (pfd[1].revents & POLLIN) {
            struct signalfd_siginfo si;
            if (read(sfd, &si, sizeof si) > 0) {
                if (!quiet) {
                    fprintf(stderr, "vecu: signal %u, stopping\n", si.ssi_signo);
                }
                running = 0;
            }
        }
        if (tfd >= 0 && (pfd[2].revents & POLLIN)) {
            uint64_t exp = 0;
            if (read(tfd, &exp, sizeof exp) == (ssize_t)sizeof exp && exp > 0U) {
                uint64_t now = mono_us();
                int64_t late = (int64_t)(now - next_deadline);
                if (late > st.max_late_us) {
                    st.max_late_us = late;
                }
                if (exp > 1U) {
                    st.missed_deadlines += exp - 1U;
                } else if (late > 200) {
                    st.missed_deadlines++;
                }
                /* a deferred sample's step is a step on its data (sync_steps), and the minimum
                 * interval counts from it */
                if (deferred) {
                    st.sync_steps++;
                } else {
                    st.timer_steps++;
                }
                now = rt_step(s, now);
                deferred = 0;
                rows_seen = 0;
                if (free_run) {
                    next_deadline += 1000U * exp;
                } else {
                    next_deadline = now + 1000U + (uint64_t)grace_us;
                    arm_abs(tfd, next_deadline, 0U);
                }
            }
        }
        if (pfd[0].revents & (POLLERR | POLLHUP | POLLNVAL)) {
            fprintf(stderr, "vecu: socket error (interface gone?), stopping\n");
            running = 0;
        }
        if (!(pfd[0].revents & POLLIN)) {
            continue;
        }
        /* Drain the socket. */
        for (int burst = 0; burst < 256; burst++) {
            union {
                struct can_frame cf;
                uint8_t raw[CANFD_MTU + 16];
            } buf;
            char ctrl[CMSG_SPACE(sizeof(uint32_t)) + 64];
            struct iovec iov = {.iov_base = &buf, .iov_len = sizeof buf};
            struct msghdr msg;
            memset(&msg, 0, sizeof msg);
            msg.msg_iov = &iov;
            msg.msg_iovlen = 1;
            msg.msg_control = ctrl;
            msg.msg_controllen = sizeof ctrl;
            ssize_t n = recvmsg(s, &msg, 0);
            if (n < 0) {
                break;   /* EAGAIN: drained */
            }
            for (struct cmsghdr *c = CMSG_FIRSTHDR(&msg); c != NULL; c = CMSG_NXTHDR(&msg, c)) {
                if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL &&
                    c->cmsg_len >= CMSG_LEN(sizeof(uint32_t))) {
                    uint32_t d;
                    memcpy(&d, CMSG_DATA(c), sizeof d);
                    if (d != st.rxq_ovfl_drops) {
                        if (!quiet) {
                            fprintf(stderr, "vecu: socket receive queue overflow: %" PRIu32
                                            " frames dropped by the kernel so far\n", d);
                        }
                        st.rxq_ovfl_drops = d;
                        health.rx_overflow = true;
                        health_dirty = 1;
                    }
                }
            }
            st.rx_frames++;
            if (n == (ssize_t)CAN_MTU && (buf.cf.can_id & CAN_ERR_FLAG) != 0U) {
                if (vecu_error_from_kernel(&buf.cf, msg.msg_flags)) {
                    st.rx_err_frames++;
                    if (vecu_error_apply(&buf.cf, &health)) {
                        health_dirty = 1;
                    }
                } else {
                    st.rx_err_forged++;
                }
                continue;
            }
            ecu_frame_t f;
            vecu_raw_result_t rr = vecu_frame_from_raw(&buf, n, &f);
            if (rr != VECU_RAW_OK) {
                st.raw_reject[rr]++;
                continue;
            }
            if (lockstep && f.id == VECU_RIG_TICK_ID) {
                uint16_t idx;
                if (!ecu_tick_index(&f, &idx)) {
                    st.raw_reject[VECU_RAW_DLC]++;
                    continue;
                }
                st.rx_tick++;
                uint32_t now = 0;
                const ecu_tick_event_t ev = ecu_tick_clock(&clk, idx, &now);
                if (ev == ECU_TICK_FIRST) {
                    for (unsigned i = 0; i < npre; i++) {
                        vecu_rx(&pre[i], now);
                    }
                    npre = 0;
                } else if (ev == ECU_TICK_BACK) {
                    st.tick_backwards++;   /* plant restarted, a duplicate or a forged tick */
                    ecu_clock_fault(&ecu);
                } else if (ev == ECU_TICK_GAP) {
                    st.tick_gaps++;
                } else {
                    /* the next tick */
                }
                if (tick_pending) {
                    st.ticks_coalesced++;
                }
                tick_pending = 1;
                tick_now = now;
                continue;
            }
            if (lockstep && !clk.started) {
                if (npre < PRE_TICK_BUF) {
                    pre[npre++] = f;
                } else {
                    st.pre_tick_dropped++;
                }
                continue;
            }
            if (tick_pending) {
                do_step(s, tick_now);      /* the tick before this sample's frames */
                tick_pending = 0;
            }
            uint32_t now = lockstep ? clk.now_us + ECU_STEP_PERIOD_US : (uint32_t)mono_us();
            vecu_rx(&f, now);
            if (!lockstep && !free_run) {
                uint8_t rows = 0;
                const ecu_rx_policy_t *tab = ecu_rx_table(&rows);
                for (uint8_t i = 0; i < rows && i < 8U; i++) {
                    if (tab[i].id == f.id) {
                        rows_seen |= 1U << i;
                    }
                }
                if (rows_seen == (1U << rows) - 1U) {
                    uint64_t t = mono_us();
                    if (st.steps > 0U && t - rt_last_step < VECU_MIN_STEP_US) {
                        /* too soon after the previous step, whatever ran it (a fast sender, or
                         * late data just after a fallback step): the timerfd runs it at the
                         * minimum, and that step is one on its data (sync_steps) */
                        st.early_deferred++;
                        deferred = 1;
                        /* next_deadline (the 1 kHz one, for missed deadlines) stays: the
                         * deferred step is early, its wake-up is not a deadline */
                        arm_abs(tfd, rt_last_step + VECU_MIN_STEP_US, 0U);
                    } else {
                        st.sync_steps++;
                        t = rt_step(s, t);
                        deferred = 0;
                        rows_seen = 0;
                        next_deadline = t + 1000U + (uint64_t)grace_us;
                        arm_abs(tfd, next_deadline, 0U);
                    }
                }
            }
        }
        if (tick_pending) {
            do_step(s, tick_now);          /* drained: the newest tick's step */
            tick_pending = 0;
        }
    }
    double wall = (double)(mono_us() - t_start) / 1e6;
    if (!quiet || stats_path == NULL) {
        fprintf(stderr,
                "vecu: summary: %" PRIu64 " steps, %" PRIu64 " frames in (%" PRIu64 " accepted, %"
                PRIu64 " rejected by the core), %" PRIu32 " dropped by socket overflow, %" PRIu64
                " frames out, %" PRIu64 " tx errors, %" PRIu64 " missed deadlines, final state %s\n",
                st.steps, st.rx_frames, st.rx_result[ECU_RX_ACCEPTED],
                st.rx_result[2] + st.rx_result[3] + st.rx_result[4] + st.rx_result[5] + st.rx_result[6],
                st.rxq_ovfl_drops, st.tx_frames, st.tx_errors, st.missed_deadlines,
                table_name(state_names, SUSPENSION_ST_STATE_COUNT, ecu_state(&ecu)));
    }
    int rc = 0;
    if (stats_file != NULL && write_stats(stats_file, stats_path, ifname, lockstep, free_run, wall) != 0) {
        rc = 1;
    }
    close(s);
    if (tfd >= 0) {
        close(tfd);
    }
    return rc;
}
