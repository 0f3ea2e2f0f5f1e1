/* LSM303D magnetometer (ST datasheet DocID023312): the thesis' part on Pololu MinIMU-9 v3
 * boards, address 0x1D (SA0 high) or 0x1E. Sensitivities are the datasheet's mgauss/LSB
 * written as µT per count (1 mgauss = 0.1 µT). */
#include "mh_sensor.h"

enum {
    WHO_AM_I = 0x0F, WHO_AM_I_VALUE = 0x49,
    OUT_X_L_M = 0x08,
    CTRL1 = 0x20, CTRL5 = 0x24, CTRL6 = 0x25, CTRL7 = 0x26,
    AUTO_INCREMENT = 0x80,
    CTRL1_BDU = 0x08,        /* accelerometer off, block data update on */
    CTRL5_M_RES_HIGH = 0x60  /* magnetic high resolution */
};

static const mh_range ranges[] = {
    {0, 200.0f, 0.0080f},
    {1, 400.0f, 0.0160f},
    {2, 800.0f, 0.0320f},
    {3, 1200.0f, 0.0479f},
};

/* M_ODR codes 3, 4, 5 = 25, 50, 100 Hz. */
static int odr_code(uint16_t rate_hz, uint8_t *code)
{
    static const uint16_t odr[] = {25, 50, 100};
    int i = mh_pick_rate(odr, 3, rate_hz);
    if (i < 0)
        return MH_EARG;
    *code = (uint8_t)(3 + i);
    return MH_OK;
}

static int lsm303d_configure(const mh_i2c *bus, uint8_t address, uint16_t rate_hz,
                              uint8_t range_code)
{
    uint8_t odr;
    if (odr_code(rate_hz, &odr) != MH_OK || mh_driver_range(&mh_lsm303d, range_code) == 0)
        return MH_EARG;
    const uint8_t writes[][2] = {
        {CTRL1, CTRL1_BDU},
        {CTRL6, (uint8_t)(range_code << 5)},
        {CTRL5, (uint8_t)(CTRL5_M_RES_HIGH | (odr << 2))},
        {CTRL7, 0x00}, /* MD = 00: continuous conversion */
    };
    return mh_i2c_write_regs(bus, address, writes, sizeof writes / sizeof writes[0]);
}

const mh_driver mh_lsm303d = {
    .name = "LSM303D",
    .ranges = ranges,
    .n_ranges = 4,
    .max_rate_hz = 100,
    .read_bytes = 9,
    .id_reg = WHO_AM_I,
    .id_value = WHO_AM_I_VALUE,
    .out_reg = OUT_X_L_M | AUTO_INCREMENT,
    .configure = lsm303d_configure,
};
