#include "mh_sensor.h"

int mh_driver_probe(const mh_driver *driver, const mh_i2c *bus, uint8_t address)
{
    return mh_i2c_check_id(bus, address, driver->id_reg, driver->id_value);
}

int mh_driver_read(const mh_driver *driver, const mh_i2c *bus, uint8_t address, int16_t xyz[3])
{
    return mh_i2c_read_xyz(bus, address, driver->out_reg, xyz);
}

const mh_range *mh_driver_range(const mh_driver *driver, uint8_t code)
{
    for (uint8_t i = 0; i < driver->n_ranges; i++)
        if (driver->ranges[i].code == code)
            return &driver->ranges[i];
    return 0;
}

int mh_pick_rate(const uint16_t *rates_hz, int n, uint16_t rate_hz)
{
    uint32_t target = (uint32_t)rate_hz + (rate_hz + 3u) / 4u;
    for (int i = 0; i < n; i++)
        if (rates_hz[i] >= target)
            return i;
    return n > 0 && rates_hz[n - 1] >= rate_hz ? n - 1 : -1;
}
