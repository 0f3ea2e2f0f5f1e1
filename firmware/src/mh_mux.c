#include "mh_mux.h"

void mh_mux_init(mh_mux *mux, mh_gpio gpio, const uint8_t select_pins[4], uint8_t enable_pin)
{
    mux->gpio = gpio;
    for (int i = 0; i < 4; i++)
        mux->select_pins[i] = select_pins[i];
    mux->enable_pin = enable_pin;
    mux->current = -1;
    mh_mux_disable(mux);
}

void mh_mux_disable(mh_mux *mux)
{
    if (mux->enable_pin != MH_PIN_NONE)
        mux->gpio.write(mux->gpio.ctx, mux->enable_pin, true);
    mux->current = -1;
}

int mh_mux_select(mh_mux *mux, uint8_t channel)
{
    if (channel >= MH_MUX_CHANNELS)
        return MH_EARG;
    if (mux->current == (int8_t)channel)
        return MH_OK;
    if (mux->enable_pin != MH_PIN_NONE)
        mux->gpio.write(mux->gpio.ctx, mux->enable_pin, true);
    for (int bit = 0; bit < 4; bit++)
        mux->gpio.write(mux->gpio.ctx, mux->select_pins[bit], (channel >> bit) & 1u);
    if (mux->enable_pin != MH_PIN_NONE)
        mux->gpio.write(mux->gpio.ctx, mux->enable_pin, false);
    mux->current = (int8_t)channel;
    return MH_OK;
}
