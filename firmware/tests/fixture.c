#include <stdio.h>
#include <string.h>

#include "fixture.h"

void fixture_wire(fixture *f, sim_kind kind, uint8_t n)
{
    memset(f, 0, sizeof *f);
    const uint8_t pins[4] = {FIX_S0, FIX_S1, FIX_S2, FIX_S3};
    sim_bus_init(&f->bus, 400000, pins, FIX_EN);
    f->i2c = sim_bus_i2c(&f->bus);
    mh_mux_init(&f->mux, sim_bus_gpio(&f->bus), pins, FIX_EN);
    const uint8_t lsm[2] = {0x1D, 0x1E}, lis[2] = {0x1C, 0x1E};
    for (uint8_t i = 0; i < n; i++) {
        uint8_t address = (kind == SIM_LSM303D ? lsm : lis)[i % 2];
        int8_t channel = (int8_t)(i / 2);
        sim_part_init(&f->parts[i], kind, address, channel);
        sim_bus_add(&f->bus, &f->parts[i]);
        f->slots[i].address = address;
        f->slots[i].mux_channel = channel;
        snprintf(f->slots[i].id, sizeof f->slots[i].id, "m%u", (unsigned)i);
    }
    f->bracket.driver = kind == SIM_LSM303D ? &mh_lsm303d : &mh_lis3mdl;
    f->bracket.bus = &f->i2c;
    f->bracket.mux = &f->mux;
    f->bracket.sensors = f->slots;
    f->bracket.n = n;
    f->bracket.bus_hz = 400000;
}

int fixture_start(fixture *f, sim_kind kind, uint8_t n, uint16_t rate_hz, uint8_t range)
{
    fixture_wire(f, kind, n);
    int up = mh_bracket_begin(&f->bracket, rate_hz, range);
    fixture_warm(f);
    return up;
}

void fixture_warm(fixture *f)
{
    uint8_t frame[MH_MAX_FRAME];
    bool streaming = f->bracket.streaming;
    f->bracket.streaming = false;
    mh_bracket_sample(&f->bracket, 0, frame, sizeof frame);
    f->bracket.streaming = streaming;
}

void fixture_fields(fixture *f, double base_ut)
{
    for (int i = 0; i < f->bracket.n; i++) {
        f->parts[i].field_ut[0] = base_ut + 10.0 * i;
        f->parts[i].field_ut[1] = -base_ut / 2 + 3.25 * i;
        f->parts[i].field_ut[2] = 20.0 - 7.5 * i;
    }
}
