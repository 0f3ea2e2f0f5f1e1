/* A simulated bracket for the tests and the vector tool: n parts of one kind behind a
 * CD74HC4067, two per channel (addresses 0x1C and 0x1E; an LSM303D pair at 0x1D, 0x1E). */
#ifndef FIXTURE_H
#define FIXTURE_H

#include "mh_bracket.h"
#include "sim.h"

typedef struct fixture {
    sim_bus bus;
    sim_part parts[MH_MAX_SENSORS];
    mh_i2c i2c;
    mh_mux mux;
    mh_sensor_slot slots[MH_MAX_SENSORS];
    mh_bracket bracket;
} fixture;

enum { FIX_S0 = 10, FIX_S1 = 11, FIX_S2 = 12, FIX_S3 = 13, FIX_EN = 14 };

/* Parts and slots wired, the bracket not yet begun. */
void fixture_wire(fixture *f, sim_kind kind, uint8_t n);
/* One tick while not streaming: the parts' first conversions after bring-up. */
void fixture_warm(fixture *f);
/* Wired, begun at rate and range, and warmed up; the number of sensors up. */
int fixture_start(fixture *f, sim_kind kind, uint8_t n, uint16_t rate_hz, uint8_t range);
/* Give part i a field distinct from every other part's (µT). */
void fixture_fields(fixture *f, double base_ut);

#endif
