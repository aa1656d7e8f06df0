/*
 * fxcore_shim.c - thin entry point for running the REAL firmware core (firmware/core, fixed
 * point) from Python through ctypes (plant_sim/control/fxcore.py). Not part of the firmware image.
 *
 * The core's configuration is compiled in (firmware/generated/ctl_config.h is per parameter
 * set), so this file is compiled once per set, against a header written by
 * `python -m plant_sim.control.design --params <set> --header build/fxcore/<set>/ctl_config.h`
 * (rule in mk/report.mk; the -I of that directory comes first). It only exposes the compiled-in
 * CTL_CONFIG_INIT: one copy per force-loop mode, identical except for .mode, so that the TDC
 * and the open-loop ("TDC OFF") runs use the same gains. Everything else the caller does
 * through the public API of firmware/core/ecu.h (ecu_init, ecu_receive, ecu_step, ...).
 */
#include <stddef.h>
#include "ecu.h"
#include "ctl_config.h"

size_t fxcore_sizeof_ecu(void);
size_t fxcore_sizeof_frame(void);
const ecu_config_t *fxcore_config(uint8_t mode);
const char *fxcore_params_name(void);
int32_t fxcore_config_word(uint8_t mode, uint8_t field);
bool fxcore_strut_active(const ecu_t *e);
uint8_t fxcore_detune(const ecu_t *e);

static ecu_config_t cfg_by_mode[2] = { CTL_CONFIG_INIT, CTL_CONFIG_INIT };

size_t fxcore_sizeof_ecu(void)
{
    return sizeof(ecu_t);
}

size_t fxcore_sizeof_frame(void)
{
    return sizeof(ecu_frame_t);
}

/* Configuration for ECU_MODE_TDC (0) or ECU_MODE_OPEN_LOOP (1); NULL for anything else. */
const ecu_config_t *fxcore_config(uint8_t mode)
{
    const ecu_config_t *c = NULL;
    if (mode <= (uint8_t)ECU_MODE_OPEN_LOOP) {
        cfg_by_mode[mode].valve.mode = mode;
        c = &cfg_by_mode[mode];
    }
    return c;
}

const char *fxcore_params_name(void)
{
    return CTL_PARAMS_NAME;
}

/* The bypass command the supervisor derives from the core: the
 * scheduler's request (ctl_strut_active) AND the state ACTIVE; false = bypass open. Read here
 * from the state until the bus carries the command. */
bool fxcore_strut_active(const ecu_t *e)
{
    return (ecu_state(e) == (uint8_t)ECU_STATE_ACTIVE) && e->tdc.strut_active;
}

/* The oscillation monitor's applied level (halvings of the TDC feedback), provisional ones
 * included; ECU_Status reports only the level learnt on clean inputs (DETUNED). */
uint8_t fxcore_detune(const ecu_t *e)
{
    return e->tdc.detune;
}

/* A few compiled-in values for cross-checks from Python (0 for an unknown field):
 * 0 g_mv_per_n, 1 gamma_max_n_per_v, 2 force_limit_n, 3 v_max_mv, 4 t_over_tau_e, 5 qual_us. */
int32_t fxcore_config_word(uint8_t mode, uint8_t field)
{
    const ecu_config_t *c = fxcore_config(mode);
    int32_t v = 0;
    if (c != NULL) {
        switch (field) {
        case 0U: v = c->tdc.g_mv_per_n; break;
        case 1U: v = c->tdc.gamma_max_n_per_v; break;
        case 2U: v = c->lqr.force_limit_n; break;
        case 3U: v = c->valve.v_max_mv; break;
        case 4U: v = c->tdc.t_over_tau_e; break;
        case 5U: v = (int32_t)c->supervisor.qual_us; break;
        default: v = 0; break;
        }
    }
    return v;
}
