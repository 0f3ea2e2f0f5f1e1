#include "mh_sensor.h"

const mh_range *mh_driver_range(const mh_driver *driver, uint8_t code)
{
    for (uint8_t i = 0; i < driver->n_ranges; i++)
        if (driver->ranges[i].code == code)
            return &driver->ranges[i];
    return 0;
}
