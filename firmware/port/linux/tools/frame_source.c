/*
 * frame_source.c - a precise 1 kHz CAN frame source: replays a recorded run's plant frames onto a
 * SocketCAN interface on a CLOCK_MONOTONIC schedule and records what the ECU answers.
 *
 *   frame_source -f RECORDING.log -I 101,102 [-t 7F0] [-R 080,300] [-i vcan0] [-o OUT.log]
 *                [--period-us 1000] [--spacing-us 0] [--speed F] [--gap MS:LEN_MS]...
 *                [--stop-at MS] [--duration S] [--lead-ms 100] [--tail-ms 100]
 *                [--stats FILE] [--rt-prio N] [-q]
 *
 * Input: a candump -L log (`(1.000000) vcan0 101#0011...`, as candump -L and canplayer use).
 * Only the IDs of -I are replayed. With -t ID (a lockstep trace: RIG_Tick closes each sample) the
 * -I frames before the k-th -t frame form sample k, sent at k * period (+ spacing between the
 * frames of a sample); without -t every frame goes at its recorded offset from the first one
 * (a trace stamped in simulated time, e.g. the rig's trace_sim.log).
 * Perturbations, in milliseconds of the recording's own time: --speed F divides every offset by F
 * (F > 1: faster than recorded); --gap AT:LEN holds the source for LEN ms before the first frame
 * at or after AT (the rest follows LEN ms later; up to 8 gaps); --stop-at AT sends nothing from AT
 * on (the source keeps listening for --tail-ms).
 * Timing: one timerfd (CLOCK_MONOTONIC, absolute) wakes the source for each sample; the frames
 * of -R (kernel filters) are read without waiting at each wake-up, with their kernel timestamps.
 * Lateness = send time - scheduled time of the first frame a wake-up sends (a late wake-up sends
 * every frame that is due by then). Handshake: after loading the recording the
 * source prints "frame_source: ready: ..." on stderr and sends its first frame --lead-ms later.
 * Output (-o): every frame sent and received in candump -L format on CLOCK_REALTIME: a sent frame
 * is stamped just before its write() (vcan delivers it in that call), a received one by the kernel
 * (SO_TIMESTAMPNS). The log is kept in memory and written at the end in time order (no file I/O in
 * the loop).
 * --stats: the counters and lateness figures as JSON. Exit status: 0, 1 on a system error, 2 on
 * bad arguments or a recording with nothing to replay.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <getopt.h>
#include <inttypes.h>
#include <net/if.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/signalfd.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

#include "port_args.h"

#define MAX_IDS 8
#define MAX_GAPS 8
#define LATE_US 200          /* a sample sent later than this after its slot counts as late */

typedef struct {
    uint32_t id;
    uint8_t dlc;
    uint8_t data[CAN_MAX_DLEN];
    int64_t offset_ns;       /* scheduled offset from the start (recording time, before speed) */
} src_frame_t;

typedef struct {
    struct timespec ts;      /* CLOCK_REALTIME */
    size_t seq;              /* logging order */
    uint32_t id;
    uint8_t dlc;
    uint8_t data[CAN_MAX_DLEN];
} log_rec_t;

typedef struct {
    int64_t at_ns, len_ns;
} gap_t;

static int quiet;

static void usage(const char *p)
{
    fprintf(stderr,
            "usage: %s -f RECORDING.log -I ID[,ID..] [-t TICK_ID] [-R ID[,ID..]] [-i IFACE] [-o OUT.log]\n"
            "       [--period-us N] [--spacing-us N] [--speed F] [--gap MS:LEN_MS]... [--stop-at MS]\n"
            "       [--duration S] [--lead-ms N] [--tail-ms N] [--stats FILE] [--rt-prio N] [-q]\n", p);
}

static int64_t ts_ns(const struct timespec *t)
{
    return (int64_t)t->tv_sec * 1000000000LL + t->tv_nsec;
}

static int64_t mono_ns(void)
{
    struct timespec t;
    if (clock_gettime(CLOCK_MONOTONIC, &t) != 0) {
        perror("frame_source: clock_gettime(CLOCK_MONOTONIC)");
        exit(1);
    }
    return ts_ns(&t);
}

static int parse_ids(const char *opt, const char *text, uint32_t *ids, unsigned *n)
{
    char buf[128];
    if (strlen(text) >= sizeof buf) {
        fprintf(stderr, "frame_source: %s %s: too long\n", opt, text);
        return -1;
    }
    strcpy(buf, text);
    *n = 0;
    for (char *save = NULL, *tok = strtok_r(buf, ",", &save); tok != NULL; tok = strtok_r(NULL, ",", &save)) {
        char *end = NULL;
        unsigned long v = strtoul(tok, &end, 16);
        if (end == tok || *end != '\0' || v > CAN_SFF_MASK || *n >= MAX_IDS) {
            fprintf(stderr, "frame_source: %s %s: expected up to %d hex 11-bit IDs joined by ','\n",
                    opt, text, MAX_IDS);
            return -1;
        }
        ids[(*n)++] = (uint32_t)v;
    }
    if (*n == 0U) {
        fprintf(stderr, "frame_source: %s %s: no ID\n", opt, text);
        return -1;
    }
    return 0;
}

static int in_set(uint32_t id, const uint32_t *ids, unsigned n)
{
    for (unsigned i = 0; i < n; i++) {
        if (ids[i] == id) {
            return 1;
        }
    }
    return 0;
}

/* One candump -L line -> timestamp, id, data; 0 if it is not a classic 11-bit data frame. */
static int parse_line(const char *line, double *t, uint32_t *id, uint8_t *dlc, uint8_t *data)
{
    char ifc[IFNAMSIZ + 1], frame[64];
    if (sscanf(line, " (%lf) %16s %63s", t, ifc, frame) != 3) {
        return 0;
    }
    char *hash = strchr(frame, '#');
    if (hash == NULL || hash - frame != 3 || hash[1] == 'R' || hash[1] == '#') {
        return 0;
    }
    *hash = '\0';
    char *end = NULL;
    *id = (uint32_t)strtoul(frame, &end, 16);
    if (*end != '\0') {
        return 0;
    }
    const char *hex = hash + 1;
    size_t len = strlen(hex);
    if (len % 2U != 0U || len / 2U > CAN_MAX_DLEN) {
        return 0;
    }
    *dlc = (uint8_t)(len / 2U);
    for (size_t i = 0; i < *dlc; i++) {
        unsigned b;
        if (sscanf(hex + 2 * i, "%2x", &b) != 1) {
            return 0;
        }
        data[i] = (uint8_t)b;
    }
    return 1;
}

/* Reads the frames to replay; returns their number (0: none) or -1 after perror. */
static long load(const char *path, const uint32_t *ids, unsigned nids, long tick_id, int64_t period_ns,
                 int64_t spacing_ns, src_frame_t **out)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        perror("frame_source: -f");
        return -1;
    }
    size_t cap = 4096, n = 0;
    src_frame_t *v = malloc(cap * sizeof *v);
    if (v == NULL) {
        perror("frame_source: malloc");
        fclose(f);
        return -1;
    }
    char line[256];
    double t0 = 0.0;
    int have_t0 = 0;
    int64_t sample = 0, in_sample = 0;
    while (fgets(line, sizeof line, f) != NULL) {
        double t;
        uint32_t id;
        uint8_t dlc, data[CAN_MAX_DLEN];
        if (!parse_line(line, &t, &id, &dlc, data)) {
            continue;
        }
        if (tick_id >= 0 && id == (uint32_t)tick_id) {
            sample++;
            in_sample = 0;
            continue;
        }
        if (!in_set(id, ids, nids)) {
            continue;
        }
        if (n == cap) {
            cap *= 2U;
            src_frame_t *nv = realloc(v, cap * sizeof *v);
            if (nv == NULL) {
                perror("frame_source: realloc");
                free(v);
                fclose(f);
                return -1;
            }
            v = nv;
        }
        if (!have_t0) {
            t0 = t;
            have_t0 = 1;
        }
        v[n].id = id;
        v[n].dlc = dlc;
        memcpy(v[n].data, data, dlc);
        v[n].offset_ns = tick_id >= 0 ? sample * period_ns + in_sample * spacing_ns
                                      : (int64_t)((t - t0) * 1e9 + 0.5);
        in_sample++;
        n++;
    }
    if (ferror(f)) {
        perror("frame_source: reading -f");
        free(v);
        fclose(f);
        return -1;
    }
    fclose(f);
    *out = v;
    return (long)n;
}

static int open_can(const char *ifname, const uint32_t *rx_ids, unsigned nrx)
{
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        perror("frame_source: socket(PF_CAN)");
        return -1;
    }
    struct can_filter flt[MAX_IDS];
    for (unsigned i = 0; i < nrx; i++) {
        flt[i].can_id = rx_ids[i];
        flt[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, nrx ? flt : NULL, (socklen_t)(nrx * sizeof flt[0])) < 0) {
        perror("frame_source: setsockopt(CAN_RAW_FILTER)");
        close(s);
        return -1;
    }
    int one = 1;
    if (setsockopt(s, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) < 0) {
        perror("frame_source: setsockopt(SO_TIMESTAMPNS)");
        close(s);
        return -1;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)if_nametoindex(ifname);
    if (addr.can_ifindex == 0) {
        perror("frame_source: if_nametoindex");
        close(s);
        return -1;
    }
    if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        perror("frame_source: bind");
        close(s);
        return -1;
    }
    return s;
}

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

static int64_t pct(const int64_t *sorted, size_t n, double p)
{
    if (n == 0U) {
        return 0;
    }
    size_t i = (size_t)(p / 100.0 * (double)(n - 1U) + 0.5);
    return sorted[i < n ? i : n - 1U];
}

typedef struct {
    log_rec_t *rec;
    size_t n, cap, full;
    uint64_t rx;
} log_t;

static void log_add(log_t *lg, const struct timespec *ts, uint32_t id, uint8_t dlc, const uint8_t *data)
{
    if (lg->n == lg->cap) {
        lg->full++;
        return;
    }
    log_rec_t *r = &lg->rec[lg->n++];
    r->ts = *ts;
    r->seq = lg->n - 1U;
    r->id = id;
    r->dlc = dlc;
    memcpy(r->data, data, dlc);
}

/* Reads every queued frame (non-blocking), logging each with its kernel timestamp. */
static int drain(int s, log_t *lg)
{
    for (;;) {
        struct can_frame cf;
        char ctrl[CMSG_SPACE(sizeof(struct timespec)) + 64];
        struct iovec iov = {.iov_base = &cf, .iov_len = sizeof cf};
        struct msghdr msg;
        memset(&msg, 0, sizeof msg);
        msg.msg_iov = &iov;
        msg.msg_iovlen = 1;
        msg.msg_control = ctrl;
        msg.msg_controllen = sizeof ctrl;
        ssize_t n = recvmsg(s, &msg, MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) {
                return 0;
            }
            perror("frame_source: recvmsg");
            return -1;
        }
        if (n != (ssize_t)CAN_MTU) {
            continue;
        }
        struct timespec ts = {0, 0};
        for (struct cmsghdr *c = CMSG_FIRSTHDR(&msg); c != NULL; c = CMSG_NXTHDR(&msg, c)) {
            if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_TIMESTAMPNS) {
                memcpy(&ts, CMSG_DATA(c), sizeof ts);
            }
        }
        lg->rx++;
        log_add(lg, &ts, cf.can_id & CAN_SFF_MASK, cf.can_dlc, cf.data);
    }
}

/* Time order (a frame received while the source was sending is logged after the send); equal
 * stamps keep their logging order. */
static int cmp_rec(const void *a, const void *b)
{
    const log_rec_t *x = a, *y = b;
    int64_t dx = ts_ns(&x->ts), dy = ts_ns(&y->ts);
    if (dx != dy) {
        return (dx > dy) - (dx < dy);
    }
    return (x->seq > y->seq) - (x->seq < y->seq);
}

static int write_log(const char *path, const char *ifname, log_t *lg)
{
    qsort(lg->rec, lg->n, sizeof lg->rec[0], cmp_rec);
    FILE *f = fopen(path, "w");
    if (f == NULL) {
        perror("frame_source: -o");
        return -1;
    }
    for (size_t i = 0; i < lg->n; i++) {
        const log_rec_t *r = &lg->rec[i];
        fprintf(f, "(%" PRId64 ".%06ld) %s %03" PRIX32 "#", (int64_t)r->ts.tv_sec, r->ts.tv_nsec / 1000L,
                ifname, r->id);
        for (unsigned b = 0; b < r->dlc; b++) {
            fprintf(f, "%02X", r->data[b]);
        }
        fputc('\n', f);
    }
    if (fclose(f) != 0) {
        perror("frame_source: -o: write");
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    const char *ifname = "vcan0", *in_path = NULL, *out_path = NULL, *stats_path = NULL;
    uint32_t ids[MAX_IDS], rx_ids[MAX_IDS];
    unsigned nids = 0, nrx = 0;
    long tick_id = -1;
    double period_us = 1000.0, spacing_us = 0.0, speed = 1.0, stop_at_ms = -1.0, duration_s = 0.0;
    double lead_ms = 100.0, tail_ms = 100.0, rt_prio = 0.0;
    gap_t gaps[MAX_GAPS];
    unsigned ngaps = 0;
    enum { OPT_PERIOD = 256, OPT_SPACING, OPT_SPEED, OPT_GAP, OPT_STOP, OPT_DURATION, OPT_LEAD, OPT_TAIL,
           OPT_STATS, OPT_PRIO };
    static const struct option opts[] = {
        { "iface", required_argument, NULL, 'i' }, { "file", required_argument, NULL, 'f' },
        { "ids", required_argument, NULL, 'I' }, { "tick", required_argument, NULL, 't' },
        { "rx", required_argument, NULL, 'R' }, { "out", required_argument, NULL, 'o' },
        { "period-us", required_argument, NULL, OPT_PERIOD }, { "spacing-us", required_argument, NULL, OPT_SPACING },
        { "speed", required_argument, NULL, OPT_SPEED }, { "gap", required_argument, NULL, OPT_GAP },
        { "stop-at", required_argument, NULL, OPT_STOP }, { "duration", required_argument, NULL, OPT_DURATION },
        { "lead-ms", required_argument, NULL, OPT_LEAD }, { "tail-ms", required_argument, NULL, OPT_TAIL },
        { "stats", required_argument, NULL, OPT_STATS }, { "rt-prio", required_argument, NULL, OPT_PRIO },
        { "quiet", no_argument, NULL, 'q' }, { "help", no_argument, NULL, 'h' }, { NULL, 0, NULL, 0 },
    };
    int opt, bad = 0;
    while ((opt = getopt_long(argc, argv, "i:f:I:t:R:o:qh", opts, NULL)) != -1) {
        double v, len;
        char *colon;
        switch (opt) {
        case 'i': ifname = optarg; break;
        case 'f': in_path = optarg; break;
        case 'I': bad |= parse_ids("-I", optarg, ids, &nids); break;
        case 'R': bad |= parse_ids("-R", optarg, rx_ids, &nrx); break;
        case 't': {
            uint32_t t[MAX_IDS];
            unsigned nt = 0;
            bad |= parse_ids("-t", optarg, t, &nt);
            tick_id = nt == 1U ? (long)t[0] : -1;
            break;
        }
        case 'o': out_path = optarg; break;
        case OPT_PERIOD: bad |= port_parse_double("frame_source", "--period-us", optarg, 100.0, 1e6, &period_us); break;
        case OPT_SPACING: bad |= port_parse_double("frame_source", "--spacing-us", optarg, 0.0, 1e5, &spacing_us); break;
        case OPT_SPEED: bad |= port_parse_double("frame_source", "--speed", optarg, 0.1, 10.0, &speed); break;
        case OPT_GAP:
            colon = strchr(optarg, ':');
            if (colon == NULL || ngaps >= MAX_GAPS) {
                fprintf(stderr, "frame_source: --gap %s: expected AT_MS:LEN_MS (at most %d gaps)\n", optarg,
                        MAX_GAPS);
                bad = 1;
                break;
            }
            *colon = '\0';
            if (port_parse_double("frame_source", "--gap AT", optarg, 0.0, 86400e3, &v) == 0 &&
                port_parse_double("frame_source", "--gap LEN", colon + 1, 0.0, 86400e3, &len) == 0) {
                gaps[ngaps].at_ns = (int64_t)(v * 1e6);
                gaps[ngaps].len_ns = (int64_t)(len * 1e6);
                ngaps++;
            } else {
                bad = 1;
            }
            break;
        case OPT_STOP: bad |= port_parse_double("frame_source", "--stop-at", optarg, 0.0, 86400e3, &stop_at_ms); break;
        case OPT_DURATION: bad |= port_parse_double("frame_source", "--duration", optarg, 0.0, 86400.0, &duration_s); break;
        case OPT_LEAD: bad |= port_parse_double("frame_source", "--lead-ms", optarg, 0.0, 60e3, &lead_ms); break;
        case OPT_TAIL: bad |= port_parse_double("frame_source", "--tail-ms", optarg, 0.0, 60e3, &tail_ms); break;
        case OPT_STATS: stats_path = optarg; break;
        case OPT_PRIO: bad |= port_parse_double("frame_source", "--rt-prio", optarg, 0.0, 99.0, &rt_prio); break;
        case 'q': quiet = 1; break;
        case 'h': usage(argv[0]); return 0;
        default: usage(argv[0]); return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "frame_source: unexpected argument %s\n", argv[optind]);
        return 2;
    }
    if (in_path == NULL || nids == 0U) {
        fprintf(stderr, "frame_source: -f RECORDING and -I IDS are required\n");
        usage(argv[0]);
        return 2;
    }
    if (bad != 0) {
        return 2;
    }
    if (strlen(ifname) >= IFNAMSIZ) {
        fprintf(stderr, "frame_source: -i %s: longer than %d characters\n", ifname, IFNAMSIZ - 1);
        return 2;
    }

    src_frame_t *fr = NULL;
    long nfr = load(in_path, ids, nids, tick_id, (int64_t)(period_us * 1e3), (int64_t)(spacing_us * 1e3), &fr);
    if (nfr < 0) {
        return 1;
    }
    /* the recording's time -> the source's schedule: duration, stop, gaps, speed */
    long nsend = 0;
    for (long i = 0; i < nfr; i++) {
        int64_t rec_ns = fr[i].offset_ns;
        if ((duration_s > 0.0 && rec_ns >= (int64_t)(duration_s * 1e9)) ||
            (stop_at_ms >= 0.0 && rec_ns >= (int64_t)(stop_at_ms * 1e6))) {
            break;
        }
        int64_t sched = (int64_t)((double)rec_ns / speed);
        for (unsigned g = 0; g < ngaps; g++) {
            if (rec_ns >= gaps[g].at_ns) {
                sched += gaps[g].len_ns;
            }
        }
        fr[i].offset_ns = sched;
        nsend++;
    }
    if (nsend == 0) {
        fprintf(stderr, "frame_source: %s: no frame with ID", in_path);
        for (unsigned i = 0; i < nids; i++) {
            fprintf(stderr, " %03" PRIX32, ids[i]);
        }
        fprintf(stderr, " to replay (candump -L lines expected)\n");
        free(fr);
        return 2;
    }

    int s = open_can(ifname, rx_ids, nrx);
    if (s < 0) {
        free(fr);
        return 1;
    }
    log_t lg = {.n = 0, .cap = (size_t)nsend * 4U + 4096U, .full = 0, .rx = 0};
    lg.rec = malloc(lg.cap * sizeof *lg.rec);
    int64_t *late = malloc((size_t)nsend * sizeof *late);
    if (lg.rec == NULL || late == NULL) {
        perror("frame_source: malloc");
        return 1;
    }
    if (rt_prio > 0.0) {
        struct sched_param sp = {.sched_priority = (int)rt_prio};
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
            perror("frame_source: sched_setscheduler(SCHED_FIFO) (running SCHED_OTHER)");
        }
        if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
            perror("frame_source: mlockall");
        }
    }
    int tfd = timerfd_create(CLOCK_MONOTONIC, TFD_CLOEXEC | TFD_NONBLOCK);
    if (tfd < 0) {
        perror("frame_source: timerfd_create");
        return 1;
    }
    sigset_t mask;
    sigemptyset(&mask);
    sigaddset(&mask, SIGINT);
    sigaddset(&mask, SIGTERM);
    if (sigprocmask(SIG_BLOCK, &mask, NULL) != 0) {
        perror("frame_source: sigprocmask");
        return 1;
    }
    int sfd = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
    if (sfd < 0) {
        perror("frame_source: signalfd");
        return 1;
    }

    int rcvbuf = 1 << 20;    /* the answers wait in the queue until the next wake-up */
    if (setsockopt(s, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf) != 0) {
        perror("frame_source: setsockopt(SO_RCVBUF)");
    }
    struct rusage ru0;
    if (getrusage(RUSAGE_SELF, &ru0) != 0) {
        perror("frame_source: getrusage");
        return 1;
    }
    const int64_t t0 = mono_ns() + (int64_t)(lead_ms * 1e6);
    /* the handshake line: the caller starts the ECU on it (it has lead_ms to come up) */
    fprintf(stderr, "frame_source: ready: %ld frames to send, the first in %.0f ms\n", nsend, lead_ms);
    fflush(stderr);
    const int64_t t_end_tail = (int64_t)(tail_ms * 1e6);
    size_t nlate = 0;
    uint64_t sent = 0, send_err = 0, late_over = 0;
    int64_t late_max = 0;
    long i = 0;
    int rc = 0;
    int64_t stop_ns = -1;
    while (rc == 0) {
        int64_t deadline = i < nsend ? t0 + fr[i].offset_ns : stop_ns;
        if (i >= nsend && stop_ns < 0) {
            stop_ns = mono_ns() + t_end_tail;
            deadline = stop_ns;
        }
        struct itimerspec its;
        memset(&its, 0, sizeof its);
        its.it_value.tv_sec = (time_t)(deadline / 1000000000LL);
        its.it_value.tv_nsec = (long)(deadline % 1000000000LL);
        if (timerfd_settime(tfd, TFD_TIMER_ABSTIME, &its, NULL) != 0) {
            perror("frame_source: timerfd_settime");
            rc = 1;
            break;
        }
        int fired = 0;
        while (!fired) {
            /* the ECU's answers are not waited for: they carry kernel timestamps and are read
             * at the next wake-up (one wake-up a sample: under TCG every switch is costly) */
            struct pollfd pfd[3] = {{.fd = tfd, .events = POLLIN}, {.fd = sfd, .events = POLLIN},
                                    {.fd = s, .events = 0}};
            if (poll(pfd, 2, -1) < 0) {
                if (errno == EINTR) {
                    continue;
                }
                perror("frame_source: poll");
                rc = 1;
                break;
            }
            if (pfd[0].revents & POLLIN) {
                uint64_t exp;
                if (read(tfd, &exp, sizeof exp) != (ssize_t)sizeof exp) {
                    if (errno == EAGAIN) {
                        continue;
                    }
                    perror("frame_source: read(timerfd)");
                    rc = 1;
                    break;
                }
                fired = 1;
            }
            if (pfd[1].revents & POLLIN) {
                fprintf(stderr, "frame_source: signal, stopping\n");
                rc = 1;
                break;
            }
        }
        if (rc == 0 && drain(s, &lg) != 0) {
            rc = 1;
        }
        if (rc != 0 || i >= nsend) {
            break;
        }
        /* every frame due now, the first one's lateness is the sample's */
        int64_t now = mono_ns();
        int64_t l = (now - deadline) / 1000;
        late[nlate++] = l;
        late_max = l > late_max ? l : late_max;
        late_over += l > LATE_US ? 1U : 0U;
        do {
            struct can_frame cf;
            memset(&cf, 0, sizeof cf);
            cf.can_id = fr[i].id;
            cf.can_dlc = fr[i].dlc;
            memcpy(cf.data, fr[i].data, fr[i].dlc);
            struct timespec ts;
            if (clock_gettime(CLOCK_REALTIME, &ts) != 0) {
                perror("frame_source: clock_gettime(CLOCK_REALTIME)");
                rc = 1;
                break;
            }
            if (write(s, &cf, sizeof cf) != (ssize_t)sizeof cf) {
                perror("frame_source: write");
                send_err++;
            } else {
                sent++;
                log_add(&lg, &ts, cf.can_id, cf.can_dlc, cf.data);
            }
            i++;
        } while (i < nsend && t0 + fr[i].offset_ns <= mono_ns());
    }
    double wall_s = (double)(mono_ns() - t0) / 1e9;
    struct rusage ru1;
    if (getrusage(RUSAGE_SELF, &ru1) != 0) {
        perror("frame_source: getrusage");
        rc = 1;
    }
    double cpu_s = (double)(ru1.ru_utime.tv_sec - ru0.ru_utime.tv_sec + ru1.ru_stime.tv_sec - ru0.ru_stime.tv_sec) +
                   (double)(ru1.ru_utime.tv_usec - ru0.ru_utime.tv_usec + ru1.ru_stime.tv_usec - ru0.ru_stime.tv_usec) / 1e6;
    qsort(late, nlate, sizeof late[0], cmp_i64);
    if (!quiet) {
        fprintf(stderr, "frame_source: %" PRIu64 " frames sent (%" PRIu64 " errors) in %zu wake-ups, %" PRIu64
                " received; lateness p50 %" PRId64 " p99 %" PRId64 " max %" PRId64 " us, %" PRIu64 " > %d us\n",
                sent, send_err, nlate, lg.rx, pct(late, nlate, 50), pct(late, nlate, 99), late_max, late_over,
                LATE_US);
    }
    if (out_path != NULL && write_log(out_path, ifname, &lg) != 0) {
        rc = 1;
    }
    if (stats_path != NULL) {
        FILE *f = fopen(stats_path, "w");
        if (f == NULL) {
            perror("frame_source: --stats");
            rc = 1;
        } else {
            fprintf(f, "{\n  \"recording\": \"%s\",\n  \"frames_in_recording\": %ld,\n  \"frames_scheduled\": %ld,\n"
                       "  \"frames_sent\": %" PRIu64 ",\n  \"send_errors\": %" PRIu64 ",\n  \"wakeups\": %zu,\n"
                       "  \"frames_received\": %" PRIu64 ",\n  \"log_full\": %zu,\n  \"late_us_p50\": %" PRId64 ",\n"
                       "  \"late_us_p99\": %" PRId64 ",\n  \"late_us_max\": %" PRId64 ",\n  \"late_over_%d_us\": %" PRIu64 ",\n"
                       "  \"period_us\": %g,\n  \"speed\": %g,\n  \"gaps\": %u,\n  \"stop_at_ms\": %g,\n  \"wall_s\": %.6f,\n"
                       "  \"lead_s\": %.3f,\n  \"cpu_s\": %.6f,\n"
                       "  \"exit\": %d\n}\n",
                    in_path, nfr, nsend, sent, send_err, nlate, lg.rx, lg.full, pct(late, nlate, 50),
                    pct(late, nlate, 99), late_max, LATE_US, late_over, period_us, speed, ngaps, stop_at_ms,
                    wall_s, lead_ms / 1e3, cpu_s, rc);
            if (fclose(f) != 0) {
                perror("frame_source: --stats: write");
                rc = 1;
            }
        }
    }
    close(sfd);
    close(tfd);
    close(s);
    free(fr);
    free(late);
    free(lg.rec);
    return rc;
}
