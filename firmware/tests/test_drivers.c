/* Each driver against its register model: identity, rate and range registers for every
 * supported setting, and readings. */
#include <math.h>

#include "check.h"
#include "sim.h"
#include "mh_mux.h"
#include "mh_sensor.h"

static void probes_tell_parts_apart(void)
{
    sim_bus bus;
    sim_part lsm, lis;
    sim_bus_init(&bus, 400000, 0, MH_PIN_NONE);
    sim_part_init(&lsm, SIM_LSM303D, 0x1D, -1);
    sim_part_init(&lis, SIM_LIS3MDL, 0x1E, -1);
    sim_bus_add(&bus, &lsm);
    sim_bus_add(&bus, &lis);
    mh_i2c i2c = sim_bus_i2c(&bus);
    CHECK(mh_driver_probe(&mh_lsm303d, &i2c, 0x1D) == MH_OK);
    CHECK(mh_driver_probe(&mh_lis3mdl, &i2c, 0x1E) == MH_OK);
    CHECK(mh_driver_probe(&mh_lsm303d, &i2c, 0x1E) == MH_EDEVICE);
    CHECK(mh_driver_probe(&mh_lis3mdl, &i2c, 0x1D) == MH_EDEVICE);
    CHECK(mh_driver_probe(&mh_lis3mdl, &i2c, 0x1C) == MH_ENACK);
}

/* Every rate from 25 Hz to the part's limit gives a continuous output at the slowest rate at
 * least 1.25 times as fast (so each tick finds a new conversion), or the part's fastest; every
 * range gives the datasheet's sensitivity. */
static void check_rates_and_ranges(const mh_driver *driver, sim_kind kind, const double *odrs,
                                   int n_odrs)
{
    sim_bus bus;
    sim_part part;
    sim_bus_init(&bus, 400000, 0, MH_PIN_NONE);
    sim_part_init(&part, kind, 0x1E, -1);
    sim_bus_add(&bus, &part);
    mh_i2c i2c = sim_bus_i2c(&bus);
    double fastest = odrs[n_odrs - 1];
    for (uint16_t rate = 25; rate <= driver->max_rate_hz; rate++) {
        CHECK(driver->configure(&i2c, 0x1E, rate, 0) == MH_OK);
        double odr = sim_part_odr_hz(&part);
        CHECK(sim_part_continuous(&part) && odr >= rate && sim_part_modes_agree(&part));
        CHECK(odr >= 1.25 * rate || odr == fastest);
        for (int i = 0; i < n_odrs; i++)
            CHECK(!(odrs[i] >= 1.25 * rate && odrs[i] < odr)); /* none slower would do */
    }
    sim_part_init(&part, kind, 0x1E, -1);
    CHECK(driver->configure(&i2c, 0x1E, (uint16_t)(driver->max_rate_hz + 1), 0) == MH_EARG);
    CHECK(!sim_part_continuous(&part)); /* nothing written for a refused setting */
    for (uint8_t r = 0; r < driver->n_ranges; r++) {
        const mh_range *range = &driver->ranges[r];
        CHECK(driver->configure(&i2c, 0x1E, 50, range->code) == MH_OK);
        CHECK(fabs(sim_part_scale_ut(&part) / range->scale_ut - 1) < 1e-6);
        CHECK(32767 * range->scale_ut >= range->full_scale_ut); /* the range fits the counts */
    }
    CHECK(driver->configure(&i2c, 0x1E, 50, 9) == MH_EARG);
}

static void lsm303d_rates_and_ranges(void)
{
    const double odrs[] = {3.125, 6.25, 12.5, 25, 50, 100};
    check_rates_and_ranges(&mh_lsm303d, SIM_LSM303D, odrs, 6);
}

static void lis3mdl_rates_and_ranges(void)
{
    const double odrs[] = {0.625, 1.25, 2.5, 5, 10, 20, 40, 80, 155, 300, 560, 1000};
    check_rates_and_ranges(&mh_lis3mdl, SIM_LIS3MDL, odrs, 12);
}

static void reads_the_field(void)
{
    const mh_driver *drivers[2] = {&mh_lsm303d, &mh_lis3mdl};
    const sim_kind kinds[2] = {SIM_LSM303D, SIM_LIS3MDL};
    for (int d = 0; d < 2; d++) {
        sim_bus bus;
        sim_part part;
        sim_bus_init(&bus, 400000, 0, MH_PIN_NONE);
        sim_part_init(&part, kinds[d], 0x1E, -1);
        sim_bus_add(&bus, &part);
        mh_i2c i2c = sim_bus_i2c(&bus);
        int16_t xyz[3];
        part.field_ut[0] = 45.5;
        part.field_ut[1] = -310.25;
        part.field_ut[2] = 12.0;
        CHECK(mh_driver_read(drivers[d], &i2c, 0x1E, xyz) == MH_OK);
        CHECK(xyz[0] == 0 && xyz[1] == 0 && xyz[2] == 0); /* powered down: no conversion yet */
        CHECK(drivers[d]->configure(&i2c, 0x1E, 50, 1) == MH_OK);
        CHECK(mh_driver_read(drivers[d], &i2c, 0x1E, xyz) == MH_OK);
        float scale = drivers[d]->ranges[1].scale_ut;
        for (int k = 0; k < 3; k++)
            CHECK(fabs(xyz[k] * scale - part.field_ut[k]) <= scale * 0.5 + 1e-3);
    }
}

void run_driver_tests(void)
{
    RUN(probes_tell_parts_apart);
    RUN(lsm303d_rates_and_ranges);
    RUN(lis3mdl_rates_and_ranges);
    RUN(reads_the_field);
}
