/* A magnetometer driver: its ranges, its fastest data rate, where its identity and output
 * registers are, and how to configure it. Probing and reading work alike on every part
 * (mh_driver_probe, mh_driver_read). The bracket selects the part's mux channel before
 * calling any of them. */
#ifndef MH_SENSOR_H
#define MH_SENSOR_H

#include "mh_i2c.h"

typedef struct mh_range {
    uint8_t code;          /* the code sent in SET RANGE and in every frame */
    float full_scale_ut;   /* ± full scale, µT */
    float scale_ut;        /* µT per count */
} mh_range;

typedef struct mh_driver {
    const char *name;
    const mh_range *ranges;
    uint8_t n_ranges;
    uint16_t max_rate_hz;    /* the part's fastest output data rate */
    uint8_t read_bytes;      /* bytes on the bus for one reading, for the bus-time budget */
    uint8_t id_reg, id_value; /* WHO_AM_I register and what it holds */
    uint8_t out_reg;         /* first output register (x low byte), with auto-increment */
    /* Continuous conversion at the output rate mh_pick_rate chooses, full scale range_code. */
    int (*configure)(const mh_i2c *bus, uint8_t address, uint16_t rate_hz, uint8_t range_code);
} mh_driver;

/* MH_OK when the part at address answers with this driver's identity. */
int mh_driver_probe(const mh_driver *driver, const mh_i2c *bus, uint8_t address);
/* The latest x, y, z counts, in the part's axes. */
int mh_driver_read(const mh_driver *driver, const mh_i2c *bus, uint8_t address, int16_t xyz[3]);

/* Index of the output rate to use for sampling at rate_hz, among a part's rates (Hz,
 * ascending): the slowest at least 1.25 × rate_hz, so every tick finds a fresh conversion
 * even when the part's clock runs a little slow, else the fastest that keeps up; -1 if none. */
int mh_pick_rate(const uint16_t *rates_hz, int n, uint16_t rate_hz);

/* The range with this code, or NULL. */
const mh_range *mh_driver_range(const mh_driver *driver, uint8_t code);

extern const mh_driver mh_lsm303d; /* the thesis' part: ±200..±1200 µT, up to 100 Hz */
extern const mh_driver mh_lis3mdl; /* the current part: ±400..±1600 µT, up to 1000 Hz */

#endif
