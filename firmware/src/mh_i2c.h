/* The one bus interface the core uses: I2C transactions and GPIO lines, provided by the
 * board layer (or by the host tests' simulated bus). Nothing here knows the vendor SDK. */
#ifndef MH_I2C_H
#define MH_I2C_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Results of bus and sensor operations: 0 is success, negative values are errors. */
enum {
    MH_OK = 0,
    MH_ENACK = -1,    /* no device acknowledged its address (absent, unpowered) */
    MH_EBUS = -2,     /* the transaction broke off (arbitration lost, stuck line, timeout) */
    MH_EDEVICE = -3,  /* a device answered but is not the part expected (WHO_AM_I) */
    MH_EARG = -4      /* a value the part or the core does not support */
};

typedef struct mh_i2c {
    void *ctx;
    /* Write n bytes to the 7-bit address, then stop. */
    int (*write)(void *ctx, uint8_t address, const uint8_t *data, size_t n);
    /* Write wn bytes, repeated start, read rn bytes, stop. */
    int (*write_read)(void *ctx, uint8_t address, const uint8_t *w, size_t wn, uint8_t *r,
                      size_t rn);
    /* Free a stuck bus (nine clock pulses and a stop); may be NULL. */
    void (*recover)(void *ctx);
} mh_i2c;

typedef struct mh_gpio {
    void *ctx;
    void (*write)(void *ctx, uint8_t pin, bool high);
} mh_gpio;

/* Read one register into *value. */
int mh_i2c_read_reg(const mh_i2c *bus, uint8_t address, uint8_t reg, uint8_t *value);

/* Write n (register, value) pairs in order; stops at the first error. */
int mh_i2c_write_regs(const mh_i2c *bus, uint8_t address, const uint8_t (*pairs)[2], size_t n);
/* MH_OK when register reg holds value (a part's identity), MH_EDEVICE when it holds another. */
int mh_i2c_check_id(const mh_i2c *bus, uint8_t address, uint8_t reg, uint8_t value);
/* Three little-endian int16 from six registers read in one auto-incrementing burst at reg. */
int mh_i2c_read_xyz(const mh_i2c *bus, uint8_t address, uint8_t reg, int16_t xyz[3]);

#endif
