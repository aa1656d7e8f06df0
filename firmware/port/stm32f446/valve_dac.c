/*
 * valve_dac.c - servo-valve voltage out of DAC1 channel 1 on PA4 (RM0390 ch. 14).
 *
 * Scaling (documented in docs/flashing.md): the DAC gives 0..VREF+ (3.3 V on the Nucleo) in
 * 4096 codes; an external differential amplifier (gain 20 V / 3.3 V = 6.06, reference VREF/2)
 * maps it to +/-10 V at the valve:
 *     V_valve = (code - 2048) * 20 V / 4096 = (code - 2048) * 4.883 mV
 *     code    = 2048 + round(mv * 4096 / 20000) = 2048 + round(mv * 128 / 625), clamped 0..4095
 * so mid-scale 2048 (= VREF/2 exactly) is 0 V, -10 V is code 0, +10 V saturates at 4095
 * (+9.995 V). 1 LSB = 4.88 mV, coarser than CMD_Voltage's 1 mV: the CAN frame reports the
 * core's value, the DAC quantises it once more (error <= 2.44 mV, 0.012 % FS).
 * Buffer on (BOFF1 = 0): the pin drives the amplifier input directly. No trigger (TEN1 = 0):
 * a write to DHR12R1 reaches the output one APB1 clock later.
 * Before valve_dac_init() and during any reset PA4 is an input (Hi-Z): the amplifier input
 * needs a divider to VREF/2 (e.g. 2 x 100 kOhm) so the valve sees 0 V then too.
 */
#include "board.h"
#include "regs.h"

#define DAC_MAX_CODE (4095)
#define PA4_SHIFT    (8U)      /* MODER4 at bits 9:8 */

static uint16_t valve_dac_code(int16_t mv)
{
    /* mv * 128 fits easily in int32 (|mv| <= 32768); round half away from zero via +/-312 */
    const int32_t num = (int32_t)mv * 128;
    int32_t q;
    if (num >= 0) {
        q = (num + 312) / 625;
    } else {
        q = -((312 - num) / 625);
    }
    int32_t code = 2048 + q;
    if (code < 0) {
        code = 0;
    } else if (code > DAC_MAX_CODE) {
        code = DAC_MAX_CODE;
    } else {
        /* in range */
    }
    return (uint16_t)code;
}

void valve_dac_init(void)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOAEN;
    RCC_APB1ENR |= RCC_APB1ENR_DACEN;
    (void)RCC_APB1ENR;                         /* read back: F4 errata "delay after an RCC peripheral clock enabling" */
    /* PA4 analog: RM0390 14.3.3 asks for analog mode to avoid parasitic consumption */
    GPIOA_MODER |= (GPIO_MODE_ANALOG << PA4_SHIFT);
    GPIOA_PUPDR &= ~(3UL << PA4_SHIFT);
    DAC_DHR12R1 = VALVE_DAC_MID;               /* load 0 V before the output is enabled */
    DAC_CR = DAC_CR_EN1;                       /* buffer on, no trigger, no wave */
}

void valve_dac_set_mv(int16_t mv)
{
    DAC_DHR12R1 = (uint32_t)valve_dac_code(mv);
}

void valve_dac_safe(void)
{
    /* register writes only: usable from HardFault with a broken stack or clock */
    RCC_APB1ENR |= RCC_APB1ENR_DACEN;
    DAC_DHR12R1 = VALVE_DAC_MID;
    DAC_CR = DAC_CR_EN1;
}
