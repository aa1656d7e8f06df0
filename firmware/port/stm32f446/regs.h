/*
 * regs.h - the STM32F446RE and Cortex-M4 registers this port uses, and nothing else.
 *
 * No vendor HAL or CMSIS exists on this machine; every definition below was written for this
 * port from the reference documents, with the section it comes from:
 *   RM0390 = STM32F446xx reference manual (ST), Rev 6; section numbers as in that revision
 *            (bxCAN = chapter 30, cross-checked against RM0390 Rev 4 "30.7.4 Identifier filtering").
 *   PM0214 = STM32 Cortex-M4 programming manual (ST) for the core peripherals (NVIC, SCB,
 *            SysTick), identical to the ARMv7-M architecture reference manual B3.
 * Base addresses: RM0390 2.2.2 "Memory map and register boundary addresses" (Table 1); they are
 * also the STM32F4 map qemu models (make boot-smoke logs each access by region name: RCC, PWR,
 * GPIOA, DAC, CAN1, IWDG), and the bxCAN offsets match RM0090 (F405/407) 32.9 as well.
 *
 * Access: REG32(addr) / REG8(addr) are volatile 32/8-bit lvalues at an absolute address. The integer-to-
 * pointer conversion is MISRA C:2012 rule 11.4 (advisory) and the function-like macro
 * Dir 4.9 (advisory): deviation D1 in misra-deviations.md, scope = this header only.
 */
#ifndef STM32F446_REGS_H
#define STM32F446_REGS_H

#include <stdint.h>

/* A host unit test (tests/test_drivers.c) may provide its own REG32/REG8 onto fake registers. */
#ifndef REG32
#define REG32(addr) (*(volatile uint32_t *)(addr))
#endif
#ifndef REG8
#define REG8(addr)  (*(volatile uint8_t *)(addr))
#endif

/* ---- FLASH interface (RM0390 3.8.1 FLASH_ACR) ---------------------------------------------- */
#define FLASH_R_BASE     (0x40023C00UL)
#define FLASH_ACR        REG32(FLASH_R_BASE + 0x00UL)
#define FLASH_ACR_LATENCY_5WS (5UL)            /* RM0390 3.4.1 Table 5: 150 < HCLK <= 180 MHz @ 2.7-3.6 V */
#define FLASH_ACR_LATENCY_MSK (0xFUL)
#define FLASH_ACR_PRFTEN (1UL << 8)
#define FLASH_ACR_ICEN   (1UL << 9)
#define FLASH_ACR_DCEN   (1UL << 10)

/* ---- PWR (RM0390 5.4.1 PWR_CR, 5.4.2 PWR_CSR; over-drive sequence 5.1.4) -------------------- */
#define PWR_BASE         (0x40007000UL)
#define PWR_CR           REG32(PWR_BASE + 0x00UL)
#define PWR_CSR          REG32(PWR_BASE + 0x04UL)
#define PWR_CR_VOS_SCALE1 (3UL << 14)          /* VOS[1:0] = 11: scale 1, needed for 180 MHz */
#define PWR_CR_ODEN      (1UL << 16)
#define PWR_CR_ODSWEN    (1UL << 17)
#define PWR_CSR_ODRDY    (1UL << 16)
#define PWR_CSR_ODSWRDY  (1UL << 17)

/* ---- RCC (RM0390 6.3) ------------------------------------------------------------------------ */
#define RCC_BASE         (0x40023800UL)
#define RCC_CR           REG32(RCC_BASE + 0x00UL)   /* 6.3.1 */
#define RCC_PLLCFGR      REG32(RCC_BASE + 0x04UL)   /* 6.3.2 */
#define RCC_CFGR         REG32(RCC_BASE + 0x08UL)   /* 6.3.3 */
#define RCC_AHB1ENR      REG32(RCC_BASE + 0x30UL)   /* 6.3.10 */
#define RCC_APB1ENR      REG32(RCC_BASE + 0x40UL)   /* 6.3.13 */
#define RCC_CSR          REG32(RCC_BASE + 0x74UL)   /* 6.3.21 */

#define RCC_CR_HSEON     (1UL << 16)
#define RCC_CR_HSERDY    (1UL << 17)
#define RCC_CR_HSEBYP    (1UL << 18)
#define RCC_CR_PLLON     (1UL << 24)
#define RCC_CR_PLLRDY    (1UL << 25)

#define RCC_PLLCFGR_M_POS   (0U)                /* PLLM[5:0]  2..63  */
#define RCC_PLLCFGR_N_POS   (6U)                /* PLLN[14:6] 50..432 */
#define RCC_PLLCFGR_SRC_HSE (1UL << 22)         /* PLLSRC */
#define RCC_PLLCFGR_Q_POS   (24U)               /* PLLQ[27:24] 2..15 */
#define RCC_PLLCFGR_R_POS   (28U)               /* PLLR[30:28] 2..7  */

#define RCC_CFGR_SW_MSK     (3UL << 0)
#define RCC_CFGR_SW_PLL     (2UL << 0)          /* SW = 10: PLL_P */
#define RCC_CFGR_SWS_MSK    (3UL << 2)
#define RCC_CFGR_SWS_PLL    (2UL << 2)
#define RCC_CFGR_HPRE_DIV1  (0UL << 4)
#define RCC_CFGR_PPRE1_DIV4 (5UL << 10)         /* APB1 = HCLK/4 = 45 MHz (max 45) */
#define RCC_CFGR_PPRE2_DIV2 (4UL << 13)         /* APB2 = HCLK/2 = 90 MHz (max 90) */
#define RCC_CFGR_PRE_MSK    ((0xFUL << 4) | (7UL << 10) | (7UL << 13))

#define RCC_AHB1ENR_GPIOAEN (1UL << 0)
#define RCC_APB1ENR_TIM2EN  (1UL << 0)
#define RCC_APB1ENR_TIM6EN  (1UL << 4)
#define RCC_APB1ENR_CAN1EN  (1UL << 25)
#define RCC_APB1ENR_PWREN   (1UL << 28)
#define RCC_APB1ENR_DACEN   (1UL << 29)

#define RCC_CSR_RMVF        (1UL << 24)
#define RCC_CSR_IWDGRSTF    (1UL << 29)

/* ---- GPIOA (RM0390 7.4) --------------------------------------------------------------------- */
#define GPIOA_BASE       (0x40020000UL)
#define GPIOA_MODER      REG32(GPIOA_BASE + 0x00UL)  /* 7.4.1: 2 bits/pin, 00 in, 01 out, 10 AF, 11 analog */
#define GPIOA_OTYPER     REG32(GPIOA_BASE + 0x04UL)  /* 7.4.2: 1 bit/pin, 0 push-pull */
#define GPIOA_OSPEEDR    REG32(GPIOA_BASE + 0x08UL)  /* 7.4.3 */
#define GPIOA_PUPDR      REG32(GPIOA_BASE + 0x0CUL)  /* 7.4.4: 2 bits/pin, 00 none, 10 pull-down */
#define GPIOA_BSRR       REG32(GPIOA_BASE + 0x18UL)  /* 7.4.7: write-only, bit n sets, bit n+16 resets */
#define GPIOA_AFRH       REG32(GPIOA_BASE + 0x24UL)  /* 7.4.10: AF of pins 8..15, 4 bits/pin */
#define GPIO_MODE_OUTPUT (1UL)
#define GPIO_MODE_AF     (2UL)
#define GPIO_MODE_ANALOG (3UL)
#define GPIO_PULL_DOWN   (2UL)
#define GPIO_AF9_CAN1    (9UL)                       /* datasheet DS10693 Table 11: PA11/PA12 AF9 */

/* ---- TIM2 (32-bit, RM0390 17.4) and TIM6 (basic, RM0390 19.4): same offsets used here ---- */
#define TIM2_BASE        (0x40000000UL)
#define TIM6_BASE        (0x40001000UL)
#define TIM_CR1(b)       REG32((b) + 0x00UL)          /* 17.4.1 / 19.4.1 */
#define TIM_DIER(b)      REG32((b) + 0x0CUL)          /* 17.4.4 / 19.4.3 */
#define TIM_SR(b)        REG32((b) + 0x10UL)          /* 17.4.5 / 19.4.4 */
#define TIM_EGR(b)       REG32((b) + 0x14UL)          /* 17.4.6 / 19.4.5 */
#define TIM_CNT(b)       REG32((b) + 0x24UL)          /* 17.4.10 / 19.4.6 */
#define TIM_PSC(b)       REG32((b) + 0x28UL)          /* 17.4.11 / 19.4.7 */
#define TIM_ARR(b)       REG32((b) + 0x2CUL)          /* 17.4.12 / 19.4.8 */
#define TIM_CR1_CEN      (1UL << 0)
#define TIM_CR1_URS      (1UL << 2)
#define TIM_DIER_UIE     (1UL << 0)
#define TIM_SR_UIF       (1UL << 0)
#define TIM_EGR_UG       (1UL << 0)

/* ---- IWDG (RM0390 20.4) ---------------------------------------------------------------------- */
#define IWDG_BASE        (0x40003000UL)
#define IWDG_KR          REG32(IWDG_BASE + 0x00UL)   /* 20.4.1 */
#define IWDG_PR          REG32(IWDG_BASE + 0x04UL)   /* 20.4.2 */
#define IWDG_RLR         REG32(IWDG_BASE + 0x08UL)   /* 20.4.3 */
#define IWDG_SR          REG32(IWDG_BASE + 0x0CUL)   /* 20.4.4 */
#define IWDG_KEY_UNLOCK  (0x5555UL)
#define IWDG_KEY_REFRESH (0xAAAAUL)
#define IWDG_KEY_START   (0xCCCCUL)
#define IWDG_SR_PVU      (1UL << 0)
#define IWDG_SR_RVU      (1UL << 1)

/* ---- DAC (RM0390 14.5) ----------------------------------------------------------------------- */
#define DAC_BASE         (0x40007400UL)
#define DAC_CR           REG32(DAC_BASE + 0x00UL)    /* 14.5.1 */
#define DAC_DHR12R1      REG32(DAC_BASE + 0x08UL)    /* 14.5.3 */
#define DAC_CR_EN1       (1UL << 0)                  /* BOFF1 (bit 1) stays 0: output buffer on */

/* ---- bxCAN1 (RM0390 30.9) -------------------------------------------------------------------- */
#define CAN1_BASE        (0x40006400UL)
#define CAN_MCR          REG32(CAN1_BASE + 0x000UL)  /* 30.9.2 */
#define CAN_MSR          REG32(CAN1_BASE + 0x004UL)
#define CAN_TSR          REG32(CAN1_BASE + 0x008UL)
#define CAN_RF0R         REG32(CAN1_BASE + 0x00CUL)
#define CAN_IER          REG32(CAN1_BASE + 0x014UL)
#define CAN_ESR          REG32(CAN1_BASE + 0x018UL)
#define CAN_BTR          REG32(CAN1_BASE + 0x01CUL)
/* TX mailbox m = 0..2 (30.9.3): TIxR, TDTxR, TDLxR, TDHxR at 0x180 + 0x10*m */
#define CAN_TIR(m)       REG32(CAN1_BASE + 0x180UL + (0x10UL * (uint32_t)(m)))
#define CAN_TDTR(m)      REG32(CAN1_BASE + 0x184UL + (0x10UL * (uint32_t)(m)))
#define CAN_TDLR(m)      REG32(CAN1_BASE + 0x188UL + (0x10UL * (uint32_t)(m)))
#define CAN_TDHR(m)      REG32(CAN1_BASE + 0x18CUL + (0x10UL * (uint32_t)(m)))
/* RX FIFO0 output mailbox (30.9.3) */
#define CAN_RI0R         REG32(CAN1_BASE + 0x1B0UL)
#define CAN_RDT0R        REG32(CAN1_BASE + 0x1B4UL)
#define CAN_RDL0R        REG32(CAN1_BASE + 0x1B8UL)
#define CAN_RDH0R        REG32(CAN1_BASE + 0x1BCUL)
/* filters (30.9.4) */
#define CAN_FMR          REG32(CAN1_BASE + 0x200UL)
#define CAN_FM1R         REG32(CAN1_BASE + 0x204UL)
#define CAN_FS1R         REG32(CAN1_BASE + 0x20CUL)
#define CAN_FFA1R        REG32(CAN1_BASE + 0x214UL)
#define CAN_FA1R         REG32(CAN1_BASE + 0x21CUL)
#define CAN_FR1(bank)    REG32(CAN1_BASE + 0x240UL + (8UL * (uint32_t)(bank)))
#define CAN_FR2(bank)    REG32(CAN1_BASE + 0x244UL + (8UL * (uint32_t)(bank)))

#define CAN_MCR_INRQ     (1UL << 0)
#define CAN_MCR_SLEEP    (1UL << 1)
#define CAN_MCR_TXFP     (1UL << 2)
#define CAN_MCR_ABOM     (1UL << 6)
#define CAN_MCR_DBF      (1UL << 16)
#define CAN_MSR_INAK     (1UL << 0)
#define CAN_MSR_SLAK     (1UL << 1)
#define CAN_TSR_TME0     (1UL << 26)
#define CAN_TSR_TME_MSK  (7UL << 26)
#define CAN_TSR_ABRQ_ALL ((1UL << 7) | (1UL << 15) | (1UL << 23))   /* ABRQ0..2 */
#define CAN_RF0R_FMP0    (3UL << 0)
#define CAN_RF0R_FOVR0   (1UL << 4)
#define CAN_RF0R_RFOM0   (1UL << 5)
#define CAN_IER_FMPIE0   (1UL << 1)
#define CAN_ESR_EPVF     (1UL << 1)
#define CAN_ESR_BOFF     (1UL << 2)
#define CAN_TIR_TXRQ     (1UL << 0)
#define CAN_ID_STID_POS  (21U)                       /* STID[10:0] in TIxR/RIxR bits 31:21 */
#define CAN_RIR_RTR      (1UL << 1)
#define CAN_RIR_IDE      (1UL << 2)
#define CAN_FMR_FINIT    (1UL << 0)
#define CAN_FILTER_BANKS_CAN1 (14U)                  /* CAN2SB reset value 14: banks 0..13 */
#define CAN_FILTER16_STID_POS (5U)                   /* 30.7.4 filter bank scale: 16-bit STID[10:0] at 15:5 */

/* ---- DBGMCU (RM0390 ch. 33 debug support, DBGMCU_APB1_FZ) -------------------------------------------------- */
#define DBGMCU_APB1_FZ   REG32(0xE0042008UL)
#define DBGMCU_IWDG_STOP (1UL << 12)

/* ---- Cortex-M4 NVIC (PM0214 4.2) ---------------------------------- */
#define NVIC_ISER(n)     REG32(0xE000E100UL + (4UL * (n)))   /* 4.2.2 */
#define NVIC_IPR_BYTE(irq) REG8(0xE000E400UL + (uint32_t)(irq))     /* 4.2.7 */

/* ---- Interrupt numbers (RM0390 10.2, Table 38 "Vector table for STM32F446xx") ------------- */
#define IRQ_CAN1_RX0     (20U)
#define IRQ_TIM6_DAC     (54U)
#define IRQ_COUNT        (97U)                       /* positions 0..96 */

#endif /* STM32F446_REGS_H */
