/* A simulated I2C bus with a CD74HC4067 on its clock line, and register-level models of the
 * LSM303D and LIS3MDL magnetometers, written from the datasheets independently of the
 * drivers. Faults: a part that stops answering, a bus error in the middle of a transaction,
 * a bus that stays stuck until it is recovered. */
#ifndef SIM_H
#define SIM_H

#include "mh_i2c.h"

#define SIM_MAX_PARTS 40

typedef enum { SIM_LSM303D, SIM_LIS3MDL } sim_kind;

typedef struct sim_part {
    sim_kind kind;
    uint8_t address;
    int8_t channel;        /* mux channel of its SCL, -1 wired directly */
    uint8_t regs[128];
    double field_ut[3];    /* the field at the part, in its axes */
    bool dead;             /* NACKs its address */
    uint32_t transactions; /* addressed to it */
} sim_part;

typedef struct sim_bus {
    sim_part *parts[SIM_MAX_PARTS];
    int n;
    uint32_t bus_hz;
    uint8_t mux_pins[4];
    uint8_t mux_enable;
    bool pins[256];
    int fail_in;            /* transactions until an injected break (-1: none) */
    size_t fail_after;      /* bytes that still get through in the broken transaction */
    bool stuck;             /* every transaction fails until recover() */
    bool stick;             /* the injected break leaves the bus stuck */
    uint32_t transactions, conflicts, recoveries, edges_while_enabled;
    uint64_t bits;          /* clocked on the bus since init */
} sim_bus;

void sim_bus_init(sim_bus *bus, uint32_t bus_hz, const uint8_t mux_pins[4], uint8_t mux_enable);
void sim_bus_add(sim_bus *bus, sim_part *part);
mh_i2c sim_bus_i2c(sim_bus *bus);
mh_gpio sim_bus_gpio(sim_bus *bus);
/* Bus time so far, µs. */
double sim_bus_time_us(const sim_bus *bus);
/* Break the n-th transaction from now after `after` bytes; stuck: until recovered. */
void sim_bus_break(sim_bus *bus, int n, size_t after, bool stuck);

/* A part at power-on (registers at their reset values, powered down). */
void sim_part_init(sim_part *part, sim_kind kind, uint8_t address, int8_t channel);
/* What the registers say: output data rate (Hz), µT per count, converting continuously. */
double sim_part_odr_hz(const sim_part *part);
double sim_part_scale_ut(const sim_part *part);
bool sim_part_continuous(const sim_part *part);
/* LIS3MDL only: X/Y and Z operating modes agree. */
bool sim_part_modes_agree(const sim_part *part);
/* Counts the part would put out for its field (rounded, clipped to int16). */
void sim_part_counts(const sim_part *part, int16_t counts[3]);

#endif
