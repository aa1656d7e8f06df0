/*
 * can_bxcan.c - CAN1 (bxCAN, RM0390 ch. 30) at 1 Mbit/s on PA11 (RX) / PA12 (TX), AF9.
 *
 * Bit timing (RM0390 30.7.7), bxCAN kernel clock = APB1 = 45 MHz (BOARD_APB1_HZ):
 *   BRP = 3          -> t_q = 3 / 45 MHz = 66.7 ns
 *   bit = SYNC 1 + BS1 12 + BS2 2 = 15 t_q = 1.000 us  -> 1 Mbit/s exactly
 *   sample point = (1 + 12) / 15 = 86.7 %   (CiA 301: 87.5 %; 45 MHz has no integer 16/8 split,
 *                   the nearest legal splits are 86.7 % (15 t_q) or 88.9 % (9 t_q, BS2 = 1 -> SJW 1))
 *   SJW = 2 t_q      (<= BS2)
 *   oscillator tolerance (ISO 11898-1): min(BS1,BS2)/(2(13*15 - BS2)) = 0.52 %,
 *                   SJW/(20*15) = 0.67 %  -> 0.52 %: fine for HSE (ST-LINK crystal, 50 ppm),
 *                   not guaranteed for HSI (1 %).
 *   CAN_BTR = SJW-1 << 24 | BS2-1 << 20 | BS1-1 << 16 | BRP-1 = 0x011B0002.
 *
 * Stale frames: before each step's frames are queued, can_abort_stale() aborts any mailbox still
 * pending from an earlier period (ABRQx), so no command is ever sent late (e.g. after bus-off).
 * Mode: ABOM = 1 (automatic bus-off recovery after 128 x 11 recessive bits, RM0390 30.7.6),
 * TXFP = 1 (mailboxes sent in request order: ecu_step's tx[0..n-1] order), NART = 0
 * (automatic retransmission), DBF = 1 (frozen while the debugger halts the core).
 * Receive: acceptance filters in 16-bit identifier-list mode (4 standard IDs per bank) built
 * from the core's RX table, FIFO0, interrupt CAN1_RX0 (FMPIE0). The ISR time-stamps each frame
 * with TIM2 and queues it; main.c drains the queue before each control step (ecu.h: receive
 * and step never run concurrently). FIFO overrun (FOVR0) or a full queue latch rx_overflow.
 * Health: ESR.EPVF -> error_passive; rising edges of ESR.BOFF, polled every 1 ms, count bus-off
 * events (a bus-off lasts >= 128 x 11 bit = 1.41 ms at 1 Mbit/s, so a 1 kHz poll sees each one).
 */
#include "board.h"
#include <stddef.h>
#include "regs.h"

#define CAN_TQ_PER_BIT  (15UL)
#define CAN_BITRATE     (1000000UL)
#define CAN_BRP         (BOARD_APB1_HZ / (CAN_TQ_PER_BIT * CAN_BITRATE))   /* = 3 */
#define CAN_BS1         (12UL)
#define CAN_BS2         (2UL)
#define CAN_SJW         (2UL)
#define CAN_BTR_VALUE   (0x011B0002UL)   /* SJW-1 = 1 @25:24, BS2-1 = 1 @22:20, BS1-1 = 11 @19:16, BRP-1 = 2 */
#define CAN_WAIT_LOOPS  (1000000UL)
#define CAN_STD_ID_MASK (0x7FFUL)
#define IRQ_PRIO_CAN_REG (0x40U)  /* level 4 of 16 in the upper nibble (4 bits implemented) */
#define CAN_RXQ_MASK    (CAN_RXQ_LEN - 1U)
#define PA11_MODER_POS  (22U)
#define PA12_MODER_POS  (24U)
#define PA11_AFRH_POS   (12U)
#define PA12_AFRH_POS   (16U)

static can_rx_item_t s_rxq[CAN_RXQ_LEN];
static volatile uint8_t s_rxq_head;     /* written by the ISR only */
static volatile uint8_t s_rxq_tail;     /* written by the thread only */
static volatile uint32_t s_rx_overflows;   /* ISR-only writer: no read-modify-write race */
static uint32_t s_tx_dropped;
static uint32_t s_tx_aborts;

_Static_assert((CAN_BRP * CAN_TQ_PER_BIT * CAN_BITRATE) == BOARD_APB1_HZ, "CAN bit time not exact");
_Static_assert((1UL + CAN_BS1 + CAN_BS2) == CAN_TQ_PER_BIT, "CAN segments do not add up");
_Static_assert(CAN_BTR_VALUE == (((CAN_SJW - 1UL) * 0x1000000UL) + ((CAN_BS2 - 1UL) * 0x100000UL) +
                                 ((CAN_BS1 - 1UL) * 0x10000UL) + (CAN_BRP - 1UL)), "CAN_BTR encoding");

static bool wait_msr(uint32_t mask, uint32_t want)
{
    uint32_t n = 0UL;
    while (((CAN_MSR & mask) != want) && (n < CAN_WAIT_LOOPS)) {
        n++;
    }
    return ((CAN_MSR & mask) == want);
}

static uint32_t filter16(uint32_t id)
{
    /* STID at 15:5, RTR = 0, IDE = 0: only standard data frames match */
    return (id & CAN_STD_ID_MASK) << CAN_FILTER16_STID_POS;
}

static void filters_init(const uint32_t *ids, uint8_t n)
{
    const uint32_t banks = ((uint32_t)n + 3UL) / 4UL;
    CAN_FMR |= CAN_FMR_FINIT;
    CAN_FA1R = 0UL;
    for (uint32_t b = 0UL; (b < banks) && (b < CAN_FILTER_BANKS_CAN1); b++) {
        uint32_t slot[4];
        for (uint32_t s = 0UL; s < 4UL; s++) {
            uint32_t i = (b * 4UL) + s;
            if (i >= (uint32_t)n) {
                i = (uint32_t)n - 1UL;          /* unused slot: repeat the last ID */
            }
            slot[s] = filter16(ids[i]);
        }
        const uint32_t bit = 1UL << b;
        CAN_FM1R |= bit;                        /* identifier list */
        CAN_FS1R &= ~bit;                       /* dual 16-bit scale */
        CAN_FFA1R &= ~bit;                      /* -> FIFO0 */
        CAN_FR1(b) = slot[0] | (slot[1] << 16);
        CAN_FR2(b) = slot[2] | (slot[3] << 16);
        CAN_FA1R |= bit;
    }
    CAN_FMR &= ~CAN_FMR_FINIT;
}

bool can_init(const uint32_t *ids, uint8_t n)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOAEN;
    RCC_APB1ENR |= RCC_APB1ENR_CAN1EN;
    (void)RCC_APB1ENR;                         /* read back: F4 errata "delay after an RCC peripheral clock enabling" */

    /* PA11 = CAN1_RX (pull-up: reads recessive without a transceiver), PA12 = CAN1_TX */
    GPIOA_MODER = (GPIOA_MODER & ~((3UL << PA11_MODER_POS) | (3UL << PA12_MODER_POS))) |
                  (GPIO_MODE_AF << PA11_MODER_POS) | (GPIO_MODE_AF << PA12_MODER_POS);
    GPIOA_AFRH = (GPIOA_AFRH & ~((0xFUL << PA11_AFRH_POS) | (0xFUL << PA12_AFRH_POS))) |
                 (GPIO_AF9_CAN1 << PA11_AFRH_POS) | (GPIO_AF9_CAN1 << PA12_AFRH_POS);
    GPIOA_OSPEEDR |= (3UL << PA12_MODER_POS);
    GPIOA_PUPDR = (GPIOA_PUPDR & ~(3UL << PA11_MODER_POS)) | (1UL << PA11_MODER_POS);

    /* sleep -> initialisation (RM0390 30.4.1) */
    CAN_MCR = (CAN_MCR & ~CAN_MCR_SLEEP) | CAN_MCR_INRQ;
    bool ok = wait_msr(CAN_MSR_INAK | CAN_MSR_SLAK, CAN_MSR_INAK);
    if (ok) {
        CAN_MCR = CAN_MCR_INRQ | CAN_MCR_ABOM | CAN_MCR_TXFP | CAN_MCR_DBF;
        CAN_BTR = CAN_BTR_VALUE;
        if (n > 0U) {
            filters_init(ids, n);
        }
        CAN_IER = CAN_IER_FMPIE0;
        NVIC_IPR_BYTE(IRQ_CAN1_RX0) = (uint8_t)IRQ_PRIO_CAN_REG;
        NVIC_ISER(IRQ_CAN1_RX0 / 32U) = 1UL << (IRQ_CAN1_RX0 % 32U);
        /* leave init: needs 11 recessive bits on RX */
        CAN_MCR &= ~CAN_MCR_INRQ;
        ok = wait_msr(CAN_MSR_INAK, 0UL);
    }
    return ok;
}

bool can_send(const ecu_frame_t *frame)
{
    bool sent = false;
    const uint32_t tsr = CAN_TSR;
    if ((frame != NULL) && ((tsr & CAN_TSR_TME_MSK) != 0UL) && (frame->dlc <= ECU_FRAME_MAX_DLC)) {
        uint32_t m = 0UL;
        while ((m < 2UL) && ((tsr & (CAN_TSR_TME0 << m)) == 0UL)) {
            m++;
        }
        const uint8_t *d = frame->data;
        CAN_TDTR(m) = (uint32_t)frame->dlc;
        CAN_TDLR(m) = (uint32_t)d[0] | ((uint32_t)d[1] << 8) | ((uint32_t)d[2] << 16) | ((uint32_t)d[3] << 24);
        CAN_TDHR(m) = (uint32_t)d[4] | ((uint32_t)d[5] << 8) | ((uint32_t)d[6] << 16) | ((uint32_t)d[7] << 24);
        CAN_TIR(m) = ((frame->id & CAN_STD_ID_MASK) << CAN_ID_STID_POS) | CAN_TIR_TXRQ;
        sent = true;
    } else {
        s_tx_dropped++;
    }
    return sent;
}

void can_abort_stale(void)
{
    /* A frame still pending from an earlier period (bus blocked, bus-off) must never go out
     * late: an old valve command is worse than a missing one (the plant times it out). */
    if ((CAN_TSR & CAN_TSR_TME_MSK) != CAN_TSR_TME_MSK) {
        CAN_TSR = CAN_TSR_ABRQ_ALL;             /* ABRQx on empty mailboxes has no effect */
        s_tx_aborts++;
    }
}

bool can_rx_pop(can_rx_item_t *out)
{
    bool got = false;
    const uint8_t tail = s_rxq_tail;
    if ((out != NULL) && (tail != s_rxq_head)) {
        *out = s_rxq[tail];
        s_rxq_tail = (uint8_t)((tail + 1U) & CAN_RXQ_MASK);
        got = true;
    }
    return got;
}

void can_health(ecu_can_health_t *health)
{
    static bool s_was_bus_off = false;
    static uint8_t s_bus_off_count = 0U;
    static uint32_t s_overflows_seen = 0U;
    const uint32_t overflows = s_rx_overflows;
    const uint32_t esr = CAN_ESR;
    const bool bus_off = ((esr & CAN_ESR_BOFF) != 0UL);
    if (bus_off && (!s_was_bus_off) && (s_bus_off_count < 255U)) {
        s_bus_off_count++;
    }
    s_was_bus_off = bus_off;
    if (health != NULL) {
        health->error_passive = ((esr & CAN_ESR_EPVF) != 0UL);
        health->bus_off_count = s_bus_off_count;
        health->rx_overflow = (overflows != s_overflows_seen);   /* since the last call */
    }
    s_overflows_seen = overflows;
}

uint32_t can_tx_dropped(void)
{
    return s_tx_dropped + s_tx_aborts;
}

void can_stop(void)
{
    CAN_IER = 0UL;
    CAN_MCR |= CAN_MCR_INRQ;                    /* stops sending after the current frame */
}

/* Vector table entry (startup.c): FIFO0 message pending. */
void CAN1_RX0_IRQHandler(void);
void CAN1_RX0_IRQHandler(void)
{
    const uint32_t now = timebase_now_us();
    uint8_t guard = 0U;
    while (((CAN_RF0R & CAN_RF0R_FMP0) != 0UL) && (guard < 3U)) {
        const uint32_t rir = CAN_RI0R;
        const uint32_t rdtr = CAN_RDT0R;
        const uint32_t lo = CAN_RDL0R;
        const uint32_t hi = CAN_RDH0R;
        CAN_RF0R = CAN_RF0R_RFOM0;              /* release the output mailbox */
        guard++;
        if ((rir & (CAN_RIR_IDE | CAN_RIR_RTR)) == 0UL) {
            const uint8_t head = s_rxq_head;
            const uint8_t next = (uint8_t)((head + 1U) & CAN_RXQ_MASK);
            if (next == s_rxq_tail) {
                s_rx_overflows++;               /* queue full: drop the newest */
            } else {
                can_rx_item_t *it = &s_rxq[head];
                it->t_us = now;
                it->frame.id = (rir >> CAN_ID_STID_POS) & CAN_STD_ID_MASK;
                uint8_t dlc = (uint8_t)(rdtr & 0xFUL);
                if (dlc > ECU_FRAME_MAX_DLC) {
                    dlc = ECU_FRAME_MAX_DLC;    /* DLC 9..15 means 8 data bytes */
                }
                it->frame.dlc = dlc;
                uint32_t sh = 0U;
                for (uint32_t i = 0UL; i < 4UL; i++) {
                    it->frame.data[i] = (uint8_t)((lo >> sh) & 0xFFUL);
                    it->frame.data[i + 4UL] = (uint8_t)((hi >> sh) & 0xFFUL);
                    sh += 8U;
                }
                s_rxq_head = next;
            }
        }
    }
    if ((CAN_RF0R & CAN_RF0R_FOVR0) != 0UL) {
        s_rx_overflows++;
        CAN_RF0R = CAN_RF0R_FOVR0;              /* rc_w1 */
    }
}
