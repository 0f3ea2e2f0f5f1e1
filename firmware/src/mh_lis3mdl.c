/* LIS3MDL magnetometer (ST datasheet DocID024204): address 0x1C (SA1 low) or 0x1E. Up to
 * 80 Hz in ultra-high-performance mode; faster rates use FAST_ODR, whose rate is set by the
 * operating mode (UHP 155, HP 300, MP 560, LP 1000 Hz). */
#include "mh_sensor.h"

enum {
    WHO_AM_I = 0x0F, WHO_AM_I_VALUE = 0x3D,
    CTRL_REG1 = 0x20, CTRL_REG2 = 0x21, CTRL_REG3 = 0x22, CTRL_REG4 = 0x23, CTRL_REG5 = 0x24,
    OUT_X_L = 0x28,
    AUTO_INCREMENT = 0x80,
    FAST_ODR = 0x02,
    BDU = 0x40,
    MODE_UHP = 3, MODE_HP = 2, MODE_MP = 1, MODE_LP = 0
};

static const mh_range ranges[] = {
    {0, 400.0f, 100.0f / 6842.0f},
    {1, 800.0f, 100.0f / 3421.0f},
    {2, 1200.0f, 100.0f / 2281.0f},
    {3, 1600.0f, 100.0f / 1711.0f},
};

/* The operating mode (X/Y and Z alike) and CTRL_REG1's rate bits for sampling at rate_hz. */
static int rate_setting(uint16_t rate_hz, uint8_t *mode, uint8_t *rate_bits)
{
    /* DO codes 0..7: 0.625, 1.25, 2.5, 5, 10, 20, 40, 80 Hz (written as their integer parts),
     * then FAST_ODR in UHP, HP, MP and LP mode */
    static const uint16_t rates[] = {0, 1, 2, 5, 10, 20, 40, 80, 155, 300, 560, 1000};
    static const uint8_t fast_mode[] = {MODE_UHP, MODE_HP, MODE_MP, MODE_LP};
    int i = mh_pick_rate(rates, 12, rate_hz);
    if (i < 0)
        return MH_EARG;
    if (i < 8) {
        *mode = MODE_UHP;
        *rate_bits = (uint8_t)(i << 2);
    } else {
        *mode = fast_mode[i - 8];
        *rate_bits = FAST_ODR;
    }
    return MH_OK;
}

static int lis3mdl_configure(const mh_i2c *bus, uint8_t address, uint16_t rate_hz,
                              uint8_t range_code)
{
    uint8_t mode, rate_bits;
    if (rate_setting(rate_hz, &mode, &rate_bits) != MH_OK
        || mh_driver_range(&mh_lis3mdl, range_code) == 0)
        return MH_EARG;
    const uint8_t writes[][2] = {
        {CTRL_REG2, (uint8_t)(range_code << 5)},
        {CTRL_REG1, (uint8_t)((mode << 5) | rate_bits)},
        {CTRL_REG4, (uint8_t)(mode << 2)}, /* Z axis in the same mode, little-endian output */
        {CTRL_REG5, BDU},
        {CTRL_REG3, 0x00}, /* MD = 00: continuous conversion */
    };
    return mh_i2c_write_regs(bus, address, writes, sizeof writes / sizeof writes[0]);
}

const mh_driver mh_lis3mdl = {
    .name = "LIS3MDL",
    .ranges = ranges,
    .n_ranges = 4,
    .max_rate_hz = 1000,
    .read_bytes = 9,
    .id_reg = WHO_AM_I,
    .id_value = WHO_AM_I_VALUE,
    .out_reg = OUT_X_L | AUTO_INCREMENT,
    .configure = lis3mdl_configure,
};
