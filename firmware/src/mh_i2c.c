#include "mh_i2c.h"

int mh_i2c_read_reg(const mh_i2c *bus, uint8_t address, uint8_t reg, uint8_t *value)
{
    return bus->write_read(bus->ctx, address, &reg, 1, value, 1);
}

int mh_i2c_write_regs(const mh_i2c *bus, uint8_t address, const uint8_t (*pairs)[2], size_t n)
{
    for (size_t i = 0; i < n; i++) {
        int rc = bus->write(bus->ctx, address, pairs[i], 2);
        if (rc != MH_OK)
            return rc;
    }
    return MH_OK;
}

int mh_i2c_check_id(const mh_i2c *bus, uint8_t address, uint8_t reg, uint8_t value)
{
    uint8_t who = 0;
    int rc = mh_i2c_read_reg(bus, address, reg, &who);
    if (rc != MH_OK)
        return rc;
    return who == value ? MH_OK : MH_EDEVICE;
}

int mh_i2c_read_xyz(const mh_i2c *bus, uint8_t address, uint8_t reg, int16_t xyz[3])
{
    uint8_t raw[6];
    int rc = bus->write_read(bus->ctx, address, &reg, 1, raw, 6);
    if (rc != MH_OK)
        return rc;
    for (int i = 0; i < 3; i++)
        xyz[i] = (int16_t)(uint16_t)(raw[2 * i] | (raw[2 * i + 1] << 8));
    return MH_OK;
}
