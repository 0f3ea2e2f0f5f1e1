/* The thesis' clock multiplexing: one CD74HC4067 routes the bus clock (SCL) to one of up to
 * 16 sensors, so identical parts with the same address share one bus (SDA is common). Every
 * channel's SCL needs its own pull-up so unselected sensors see an idle clock. */
#ifndef MH_MUX_H
#define MH_MUX_H

#include "mh_i2c.h"

#define MH_MUX_CHANNELS 16
#define MH_PIN_NONE 0xFF

typedef struct mh_mux {
    mh_gpio gpio;
    uint8_t select_pins[4]; /* S0..S3 */
    uint8_t enable_pin;     /* active-low EN; MH_PIN_NONE when tied low */
    int8_t current;         /* selected channel, -1 when disabled or unknown */
} mh_mux;

/* A mux on these pins, disabled (no channel selected). */
void mh_mux_init(mh_mux *mux, mh_gpio gpio, const uint8_t select_pins[4], uint8_t enable_pin);
/* Route SCL to channel 0..15: disabled while the select lines change, so no other sensor sees
 * a clock edge. Returns MH_EARG for a channel out of range. */
int mh_mux_select(mh_mux *mux, uint8_t channel);
/* No channel connected. */
void mh_mux_disable(mh_mux *mux);

#endif
