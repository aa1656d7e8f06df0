/*
 * board.h - the STM32F446RE port's drivers (Nucleo-F446RE). Each driver is one .c file here;
 * main.c glues them to the portable core (firmware/core/ecu.h). No HAL: registers in regs.h.
 *
 * Pins: CAN1_RX = PA11, CAN1_TX = PA12 (AF9); valve DAC1_OUT1 = PA4; bypass solenoid = PA8
 * (high = energised = bypass closed). See docs/flashing.md.
 */
#ifndef STM32F446_BOARD_H
#define STM32F446_BOARD_H

#include <stdint.h>
#include <stdbool.h>
#include "ecu_port.h"

/* ---- clock.c: HSE 8 MHz bypass (ST-LINK MCO) or HSI 16 MHz -> PLL 180 MHz ------------- */
#define BOARD_SYSCLK_HZ   (180000000UL)
#define BOARD_APB1_HZ     (45000000UL)    /* bxCAN, DAC, IWDG interface */
#define BOARD_TIMCLK1_HZ  (90000000UL)    /* TIM2..7: 2 x APB1 because the APB1 prescaler != 1 */

typedef enum {
    CLOCK_HSE_PLL = 0,      /* 8 MHz from the ST-LINK MCO, bypass mode (Nucleo default) */
    CLOCK_HSI_PLL = 1,      /* HSE did not start: HSI 16 MHz RC, +/-1 %: beyond the 0.5 % CAN tolerance */
    CLOCK_FAILED = 2        /* PLL or over-drive did not lock: running on HSI 16 MHz */
} clock_source_t;

clock_source_t clock_init(void);

/* ---- timebase.c: TIM2 free-running 1 MHz (now_us), TIM6 1 kHz control tick ------------- */
void timebase_init(void);
uint32_t timebase_now_us(void);
/* Number of TIM6 update events since boot (written by the TIM6 ISR). */
uint32_t timebase_ticks(void);
/* Restart the TIM6 period now (PORT_SYNC: the next update comes PORT_TICK_US after a step). */
void timebase_rearm(void);
/* The main loop has seen the tick count `ticks` (arms the stall check, timebase.c). */
void timebase_serviced(uint32_t ticks);
#define PORT_STALL_TICKS  (2UL)     /* ticks unseen by the loop: outputs safe (before the IWDG) */
#ifndef PORT_SYNC
#define PORT_SYNC 1
#endif
#define PORT_TICK_US      (1200UL)  /* PORT_SYNC fallback: step anyway 1.2 ms after the last */
#if (PORT_SYNC != 0) && (PORT_SYNC != 1)
#error "PORT_SYNC must be 0 or 1"
#endif

/* ---- valve_dac.c: DAC1 channel 1 on PA4, mid-scale = 0 V at the valve ------------------- */
#define VALVE_DAC_MID     (2048U)
void valve_dac_init(void);
void valve_dac_set_mv(int16_t mv);
void valve_dac_safe(void);                    /* mid-scale now; safe to call from a fault */

/* ---- bypass_gpio.c: bypass-valve solenoid on PA8, low = de-energised = bypass open -------- */
void bypass_init(void);                       /* pin driven low (de-energised), then output */
void bypass_set(bool energise);               /* true only for the core's active strut */
void bypass_safe(void);                       /* de-energised now; safe to call from a fault */

/* ---- can_bxcan.c: CAN1, 1 Mbit/s ---------------------------------------------------------- */
#define CAN_RXQ_LEN       (16U)               /* power of two */
typedef struct {
    ecu_frame_t frame;
    uint32_t t_us;                            /* TIM2 time stamp taken in the RX ISR */
} can_rx_item_t;

/* Init pins, bit timing, list-mode filters for ids[0..n-1] (n <= 4 * 14), FIFO0 IRQ.
 * Returns false if the controller did not leave initialisation mode (no transceiver/bus). */
bool can_init(const uint32_t *ids, uint8_t n);
bool can_send(const ecu_frame_t *frame);      /* false: no free mailbox (frame dropped) */
void can_abort_stale(void);                   /* abort frames still pending from an earlier step */
bool can_rx_pop(can_rx_item_t *out);          /* thread side of the ISR -> main queue */
/* Health for the core: error passive now, bus-off rising edges, overflow since last call. */
void can_health(ecu_can_health_t *health);
uint32_t can_tx_dropped(void);               /* frames dropped or aborted (debugger aid) */
void can_stop(void);                          /* fault path: leave the bus (INRQ) */

/* ---- iwdg.c ---------------------------------------------------------------------------- */
void iwdg_init(void);
void iwdg_refresh(void);
bool iwdg_caused_reset(void);                 /* reads and clears the RCC reset flags */

/* ---- startup.c ------------------------------------------------------------------------- */
void fault_safe_state(void);                  /* bypass open, valve 0 V, CAN off, wait for the IWDG */
void cpu_sleep(void);                         /* WFI until the next interrupt (main loop) */

#endif /* STM32F446_BOARD_H */
