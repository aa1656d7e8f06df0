/*
 * test_drivers.c - host unit tests (cmocka) of the STM32F446 drivers' logic on fake registers:
 * REG32/REG8 are redirected to a sparse register file, so the real driver sources run on the
 * host unchanged. Checked: DAC scaling and its safe value, the bypass solenoid pin (de-energised
 * after init, following the core's ecu_strut_active(), de-energised by the fault path), bxCAN bit timing / mode / 16-bit
 * list filters from the core's RX table, TX mailbox encoding and stale-frame abort, the RX ISR's
 * decoding into the queue, overflow and bus-off counting for the status frame, TIM6 ticks.
 * Not a model of the hardware: bits that hardware sets (INAK, FMP0 ...) are set by the test.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#define FAKE_REGS 256
static struct { uint32_t addr; uint32_t val; } g_regs[FAKE_REGS];
static int g_nregs;

static volatile uint32_t *fake_reg(uint32_t addr)
{
    for (int i = 0; i < g_nregs; i++) {
        if (g_regs[i].addr == addr) {
            return &g_regs[i].val;
        }
    }
    assert_true(g_nregs < FAKE_REGS);
    g_regs[g_nregs].addr = addr;
    g_regs[g_nregs].val = 0U;
    return &g_regs[g_nregs++].val;
}

static volatile uint8_t *fake_reg8(uint32_t addr)
{
    return (volatile uint8_t *)fake_reg(addr);   /* one byte per address is enough here */
}

#define REG32(addr) (*fake_reg((uint32_t)(addr)))
#define REG8(addr)  (*fake_reg8((uint32_t)(addr)))

/* startup.c's fault path, faked: the stall check (timebase.c) calls it */
static int g_fault_calls;
void fault_safe_state(void);
void fault_safe_state(void)
{
    g_fault_calls++;
}

/* the drivers under test, compiled into this file */
#include "../bypass_gpio.c"
#include "../valve_dac.c"
#include "../can_bxcan.c"
#include "../timebase.c"

#include "fw_test.h"   /* the core's cmocka helpers: hand-made config, sealed sensor frames */

static uint32_t rd(uint32_t addr) { return *fake_reg(addr); }
static void wr(uint32_t addr, uint32_t v) { *fake_reg(addr) = v; }

static int reset_regs(void **state)
{
    (void)state;
    g_nregs = 0;
    memset(g_regs, 0, sizeof(g_regs));
    return 0;
}

static void test_dac_scaling(void **state)
{
    (void)state;
    valve_dac_init();
    assert_int_equal(rd(DAC_BASE + 0x08U), 2048U);          /* 0 V loaded ... */
    assert_int_equal(rd(DAC_BASE + 0x00U), DAC_CR_EN1);     /* ... then enabled, buffer on */
    const struct { int16_t mv; uint32_t code; } cases[] = {
        { 0, 2048U }, { 10000, 4095U }, { -10000, 0U }, { 4883, 3048U }, { -4883, 1048U },
        { 3, 2049U }, { -3, 2047U }, { 2, 2048U }, { -2, 2048U }, { 32767, 4095U }, { -32768, 0U },
        { 9995, 4095U }, { -9995, 1U },
    };
    for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
        valve_dac_set_mv(cases[i].mv);
        assert_int_equal(rd(DAC_BASE + 0x08U), cases[i].code);
    }
    valve_dac_safe();
    assert_int_equal(rd(DAC_BASE + 0x08U), 2048U);
}

/* PA8 (bypass solenoid): BSRR bit 8 sets the pin (energised, bypass closed), bit 24 resets it
 * (de-energised, bypass open); MODER8/PUPDR8 at bits 17:16. */
#define BSRR_ADDR     (GPIOA_BASE + 0x18U)
#define BYP_ON        (1UL << 8)
#define BYP_OFF       (1UL << 24)
#define MODER8(v)     (((v) >> 16) & 3U)

/* After reset (register file at its reset value: PA8 an input, no pull) bypass_init leaves the
 * solenoid de-energised: latch low, push-pull output, internal pull-down; it never sets the pin. */
static void test_bypass_init_de_energised(void **state)
{
    (void)state;
    assert_int_equal(MODER8(rd(GPIOA_BASE + 0x00U)), 0U);   /* reset: input (Hi-Z): external pull-down holds it */
    wr(GPIOA_BASE + 0x04U, 1UL << 8);                        /* even with open-drain left over */
    bypass_init();
    assert_int_equal(rd(BSRR_ADDR), BYP_OFF);
    assert_int_equal(MODER8(rd(GPIOA_BASE + 0x00U)), 1U);   /* general-purpose output */
    assert_int_equal(rd(GPIOA_BASE + 0x04U) & (1UL << 8), 0U);        /* push-pull */
    assert_int_equal((rd(GPIOA_BASE + 0x0CU) >> 16) & 3U, 2U);        /* pull-down */
    assert_true((rd(RCC_BASE + 0x30U) & RCC_AHB1ENR_GPIOAEN) != 0U);
    bypass_set(true);
    assert_int_equal(rd(BSRR_ADDR), BYP_ON);
    bypass_set(false);
    assert_int_equal(rd(BSRR_ADDR), BYP_OFF);
}

/* The pin follows the core exactly as main.c's control_step drives it
 * (bypass_set(ecu_strut_active(&ecu)) after each ecu_step): de-energised while the core has no
 * data and while it qualifies, energised from the first ACTIVE step, de-energised again on the
 * step the inputs time out, and never energised on a configuration the core rejected. */
static void test_bypass_follows_core(void **state)
{
    (void)state;
    static ecu_t ecu;
    static ecu_config_t cfg;
    cfg = fw_cfg();
    bypass_init();
    assert_int_equal(ecu_init(&ecu, &cfg), ECU_OK);
    const int16_t x[4] = { -2000, 0, 0, 0 };
    ecu_frame_t tx[ECU_TX_MAX];
    uint32_t k = 0U;
    for (; k < 10U; k++) {                                   /* no sensor data */
        (void)ecu_step(&ecu, k * 1000U + 100U, tx, (uint8_t)ECU_TX_MAX);
        bypass_set(ecu_strut_active(&ecu));
        assert_int_equal(rd(BSRR_ADDR), BYP_OFF);
    }
    uint32_t first_on = 0U;
    for (; k < 60U; k++) {                                   /* valid data: qualify, then ACTIVE */
        fw_feed(&ecu, k, k * 1000U, x, 0);
        (void)ecu_step(&ecu, k * 1000U + 100U, tx, (uint8_t)ECU_TX_MAX);
        bypass_set(ecu_strut_active(&ecu));
        if ((first_on == 0U) && (rd(BSRR_ADDR) == BYP_ON)) {
            first_on = k;
        }
        assert_int_equal(rd(BSRR_ADDR), (ecu_state(&ecu) == ECU_STATE_ACTIVE) ? BYP_ON : BYP_OFF);
    }
    assert_int_equal(first_on, 10U + 20U);                   /* after the 20 ms qualification */
    uint32_t off_after = 0U;
    for (uint32_t i = 1U; i <= 60U; i++, k++) {              /* data stops */
        (void)ecu_step(&ecu, k * 1000U + 100U, tx, (uint8_t)ECU_TX_MAX);
        bypass_set(ecu_strut_active(&ecu));
        if ((off_after == 0U) && (rd(BSRR_ADDR) == BYP_OFF)) {
            off_after = i;
        }
        if (off_after != 0U) {
            assert_int_equal(rd(BSRR_ADDR), BYP_OFF);         /* stays open through ramp and FAILSAFE */
        }
    }
    assert_true((off_after >= 1U) && (off_after <= 4U));     /* 3.5 ms timeout + the step */
    assert_int_equal(ecu_state(&ecu), ECU_STATE_FAILSAFE);
    cfg.valve.v_max_mv = 0;                                        /* rejected: ecu_step never runs */
    assert_int_not_equal(ecu_init(&ecu, &cfg), ECU_OK);
    bypass_set(ecu_strut_active(&ecu));
    assert_int_equal(rd(BSRR_ADDR), BYP_OFF);
}

/* fault_safe_state()'s first action: pin low and an output again, from any state, with the GPIO
 * clock re-enabled (register writes only: no stack, no clock assumptions). */
static void test_bypass_safe_from_fault(void **state)
{
    (void)state;
    bypass_init();
    bypass_set(true);
    wr(GPIOA_BASE + 0x00U, 0xFFFFFFFFU);                     /* MODER corrupted (analog) */
    wr(RCC_BASE + 0x30U, 0U);                                /* GPIOA clock off */
    bypass_safe();
    assert_int_equal(rd(BSRR_ADDR), BYP_OFF);
    assert_int_equal(MODER8(rd(GPIOA_BASE + 0x00U)), 1U);
    assert_int_equal(rd(GPIOA_BASE + 0x00U) | (3UL << 16), 0xFFFFFFFFU);   /* other pins untouched */
    assert_true((rd(RCC_BASE + 0x30U) & RCC_AHB1ENR_GPIOAEN) != 0U);
}

static void test_can_init_timing_and_filters(void **state)
{
    (void)state;
    const uint32_t ids[3] = { 0x101U, 0x102U, 0x7F0U };
    wr(CAN1_BASE + 0x004U, CAN_MSR_INAK);          /* hardware acknowledges init mode */
    assert_false(can_init(ids, 3U));               /* INAK never clears: no bus -> false */
    assert_int_equal(rd(CAN1_BASE + 0x01CU), 0x011B0002U);
    const uint32_t mcr = rd(CAN1_BASE + 0x000U);
    assert_true((mcr & CAN_MCR_ABOM) && (mcr & CAN_MCR_TXFP) && (mcr & CAN_MCR_DBF));
    assert_false(mcr & CAN_MCR_INRQ);              /* init left (requested) */
    assert_int_equal(rd(CAN1_BASE + 0x240U), (0x101U << 5) | ((0x102U << 5) << 16));
    assert_int_equal(rd(CAN1_BASE + 0x244U), (0x7F0U << 5) | ((0x7F0U << 5) << 16));
    assert_int_equal(rd(CAN1_BASE + 0x204U) & 1U, 1U);        /* list mode */
    assert_int_equal(rd(CAN1_BASE + 0x20CU) & 1U, 0U);        /* 16-bit scale */
    assert_int_equal(rd(CAN1_BASE + 0x214U) & 1U, 0U);        /* FIFO0 */
    assert_int_equal(rd(CAN1_BASE + 0x21CU), 1U);             /* only bank 0 active */
    assert_int_equal(rd(CAN1_BASE + 0x200U) & CAN_FMR_FINIT, 0U);
    assert_int_equal(rd(CAN1_BASE + 0x014U), CAN_IER_FMPIE0);
    /* PA11/PA12 alternate function 9 */
    assert_int_equal((rd(GPIOA_BASE + 0x24U) >> 12) & 0xFFU, 0x99U);
    assert_int_equal((rd(GPIOA_BASE + 0x00U) >> 22) & 0xFU, 0xAU);
}

static void test_can_send_and_abort(void **state)
{
    (void)state;
    ecu_frame_t f = { 0x080U, 6U, { 0xAB, 0x12, 0x34, 0x56, 0x78, 0x9A, 0, 0 } };
    wr(CAN1_BASE + 0x008U, CAN_TSR_TME_MSK);       /* all mailboxes empty */
    assert_true(can_send(&f));
    assert_int_equal(rd(CAN1_BASE + 0x180U), (0x080U << 21) | CAN_TIR_TXRQ);
    assert_int_equal(rd(CAN1_BASE + 0x184U), 6U);
    assert_int_equal(rd(CAN1_BASE + 0x188U), 0x563412ABU);
    assert_int_equal(rd(CAN1_BASE + 0x18CU), 0x00009A78U);
    wr(CAN1_BASE + 0x008U, 1UL << 28);             /* only mailbox 2 empty */
    assert_true(can_send(&f));
    assert_int_equal(rd(CAN1_BASE + 0x1A0U), (0x080U << 21) | CAN_TIR_TXRQ);
    wr(CAN1_BASE + 0x008U, 0U);                    /* none empty: dropped, counted */
    const uint32_t before = can_tx_dropped();
    assert_false(can_send(&f));
    assert_int_equal(can_tx_dropped(), before + 1U);
    can_abort_stale();                             /* pending mailboxes -> abort requested */
    assert_int_equal(rd(CAN1_BASE + 0x008U), CAN_TSR_ABRQ_ALL);
    wr(CAN1_BASE + 0x008U, CAN_TSR_TME_MSK);
    can_abort_stale();                             /* nothing pending: no abort */
    assert_int_equal(rd(CAN1_BASE + 0x008U), CAN_TSR_TME_MSK);
}

static void test_can_rx_isr_queue_and_health(void **state)
{
    (void)state;
    can_rx_item_t it;
    while (can_rx_pop(&it)) {
    }
    wr(TIM2_BASE + 0x24U, 123456U);                /* time stamp source */
    wr(CAN1_BASE + 0x00CU, 1U);                    /* FMP0 = 1 */
    wr(CAN1_BASE + 0x1B0U, 0x101U << 21);
    wr(CAN1_BASE + 0x1B4U, 8U);
    wr(CAN1_BASE + 0x1B8U, 0x44332211U);
    wr(CAN1_BASE + 0x1BCU, 0x88776655U);
    CAN1_RX0_IRQHandler();                         /* RFOM0 write clears FMP0 in the fake */
    assert_true(can_rx_pop(&it));
    assert_int_equal(it.frame.id, 0x101U);
    assert_int_equal(it.frame.dlc, 8U);
    assert_int_equal(it.t_us, 123456U);
    for (uint8_t i = 0U; i < 8U; i++) {
        assert_int_equal(it.frame.data[i], (uint8_t)(0x11U * (i + 1U)));
    }
    assert_false(can_rx_pop(&it));
    /* an extended-ID frame is dropped; a DLC of 12 is read as 8 bytes */
    wr(CAN1_BASE + 0x00CU, 1U);
    wr(CAN1_BASE + 0x1B0U, (0x101U << 21) | CAN_RIR_IDE);
    CAN1_RX0_IRQHandler();
    assert_false(can_rx_pop(&it));
    wr(CAN1_BASE + 0x00CU, 1U);
    wr(CAN1_BASE + 0x1B0U, 0x102U << 21);
    wr(CAN1_BASE + 0x1B4U, 12U);
    CAN1_RX0_IRQHandler();
    assert_true(can_rx_pop(&it));
    assert_int_equal(it.frame.dlc, 8U);
    /* queue overflow and FIFO overrun -> rx_overflow once, then clear */
    ecu_can_health_t h;
    can_health(&h);
    assert_false(h.rx_overflow);
    for (unsigned i = 0; i < CAN_RXQ_LEN + 2U; i++) {
        wr(CAN1_BASE + 0x00CU, 1U);
        wr(CAN1_BASE + 0x1B0U, 0x102U << 21);
        CAN1_RX0_IRQHandler();
    }
    can_health(&h);
    assert_true(h.rx_overflow);
    can_health(&h);
    assert_false(h.rx_overflow);
    wr(CAN1_BASE + 0x00CU, CAN_RF0R_FOVR0);
    CAN1_RX0_IRQHandler();
    can_health(&h);
    assert_true(h.rx_overflow);
    /* error passive and bus-off edges */
    const uint8_t b0 = h.bus_off_count;
    wr(CAN1_BASE + 0x018U, CAN_ESR_EPVF | CAN_ESR_BOFF);
    can_health(&h);
    assert_true(h.error_passive);
    can_health(&h);                                /* still bus-off: same event */
    assert_int_equal(h.bus_off_count, (uint8_t)(b0 + 1U));
    wr(CAN1_BASE + 0x018U, 0U);
    can_health(&h);
    assert_false(h.error_passive);
    wr(CAN1_BASE + 0x018U, CAN_ESR_BOFF);
    can_health(&h);
    assert_int_equal(h.bus_off_count, (uint8_t)(b0 + 2U));
}

static void test_timebase(void **state)
{
    (void)state;
    timebase_init();
    assert_int_equal(rd(TIM6_BASE + 0x28U), 89U);            /* 90 MHz / 90 = 1 MHz */
    assert_int_equal(rd(TIM2_BASE + 0x28U), 89U);
    assert_int_equal(rd(TIM6_BASE + 0x2CU), PORT_TICK_US - 1U);
    assert_int_equal(rd(TIM2_BASE + 0x2CU), 0xFFFFFFFFU);
    const uint32_t t = timebase_ticks();
    wr(TIM6_BASE + 0x10U, TIM_SR_UIF);
    TIM6_DAC_IRQHandler();
    assert_int_equal(timebase_ticks(), t + 1U);
    TIM6_DAC_IRQHandler();                         /* flag cleared: no double count */
    assert_int_equal(timebase_ticks(), t + 1U);
    wr(TIM6_BASE + 0x24U, 700U);
    timebase_rearm();
    assert_int_equal(rd(TIM6_BASE + 0x24U), 0U);
}

static void tick(void)
{
    wr(TIM6_BASE + 0x10U, TIM_SR_UIF);
    TIM6_DAC_IRQHandler();
}

/* The stall check: unarmed during initialisation; armed, PORT_STALL_TICKS ticks the loop has not
 * seen take the outputs safe (fault_safe_state), and a loop that keeps reporting never does. */
static void test_timebase_stall_check(void **state)
{
    (void)state;
    timebase_init();
    g_fault_calls = 0;
    for (int i = 0; i < 10; i++) {
        tick();                                    /* e.g. can_init waiting for the bus */
    }
    assert_int_equal(g_fault_calls, 0);
    timebase_serviced(timebase_ticks());           /* main's loop starts */
    for (int i = 0; i < 100; i++) {
        tick();
        timebase_serviced(timebase_ticks());       /* the loop sees every tick */
    }
    assert_int_equal(g_fault_calls, 0);
    tick();                                        /* one unseen tick: a slow step, no stall */
    assert_int_equal(g_fault_calls, 0);
    timebase_serviced(timebase_ticks());
    for (uint32_t i = 0U; i + 1U < PORT_STALL_TICKS; i++) {
        tick();
    }
    assert_int_equal(g_fault_calls, 0);
    tick();                                        /* PORT_STALL_TICKS unseen: stalled */
    assert_int_equal(g_fault_calls, 1);
    /* TIM6 preempts CAN RX (a lower number is a higher priority): a stuck CAN ISR is caught */
    assert_int_equal(*fake_reg8(0xE000E400U + IRQ_TIM6_DAC), IRQ_PRIO_TICK_REG);
    assert_true(IRQ_PRIO_TICK_REG < IRQ_PRIO_CAN_REG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_dac_scaling, reset_regs),
        cmocka_unit_test_setup(test_bypass_init_de_energised, reset_regs),
        cmocka_unit_test_setup(test_bypass_follows_core, reset_regs),
        cmocka_unit_test_setup(test_bypass_safe_from_fault, reset_regs),
        cmocka_unit_test_setup(test_can_init_timing_and_filters, reset_regs),
        cmocka_unit_test_setup(test_can_send_and_abort, reset_regs),
        cmocka_unit_test_setup(test_can_rx_isr_queue_and_health, reset_regs),
        cmocka_unit_test_setup(test_timebase, reset_regs),
        cmocka_unit_test_setup(test_timebase_stall_check, reset_regs),
    };
    return cmocka_run_group_tests_name("stm32f446 drivers (host, fake registers)", tests, NULL, NULL);
}
