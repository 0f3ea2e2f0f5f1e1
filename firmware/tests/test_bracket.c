/* The bracket on the simulated bus: wiring checks, one frame per tick with every sensor,
 * the scheduler's clock, and what happens when a sensor or the bus fails. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "fixture.h"

static int16_t count_at(const uint8_t *frame, int sensor, int axis)
{
    return (int16_t)mh_get_u16(frame + MH_FRAME_HEADER + 6 * sensor + 2 * axis);
}

static uint32_t seq_of(const uint8_t *frame)
{
    return (uint32_t)frame[2] | (uint32_t)frame[3] << 8 | (uint32_t)frame[4] << 16
           | (uint32_t)frame[5] << 24;
}

/* Sensor i's counts in the frame match its part's field. */
static bool reads_match(const fixture *f, const uint8_t *frame, int i)
{
    int16_t want[3];
    sim_part_counts(&f->parts[i], want);
    for (int k = 0; k < 3; k++)
        if (count_at(frame, i, k) != (want[k] == MH_NO_READING ? -MH_SATURATED : want[k]))
            return false;
    return true;
}

static fixture fx; /* large: kept off the stack */

static void identical_parts_behind_the_mux(void)
{
    CHECK(fixture_start(&fx, SIM_LIS3MDL, 8, 100, 0) == 8);
    CHECK(fx.bus.conflicts == 0 && fx.bus.edges_while_enabled == 0);
    for (int i = 0; i < 8; i++)
        CHECK(sim_part_continuous(&fx.parts[i]) && sim_part_odr_hz(&fx.parts[i]) >= 100);
    CHECK(fixture_start(&fx, SIM_LSM303D, 4, 50, 1) == 4);
    CHECK(fx.bus.conflicts == 0 && fx.bus.edges_while_enabled == 0);
}

static void plain_addressing_without_a_mux(void)
{
    fixture_wire(&fx, SIM_LIS3MDL, 2);
    fx.bracket.mux = 0;
    for (int i = 0; i < 2; i++)
        fx.parts[i].channel = fx.slots[i].mux_channel = -1; /* 0x1C and 0x1E on one bus */
    CHECK(mh_bracket_begin(&fx.bracket, 200, 0) == 2);
    fixture_fields(&fx, 30);
    uint8_t frame[MH_MAX_FRAME];
    fx.bracket.streaming = true;
    /* the first tick after power-up: no conversion yet, so no reading rather than a stale one */
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) == 16 + 12 + 2);
    CHECK(count_at(frame, 0, 0) == MH_NO_READING && count_at(frame, 1, 2) == MH_NO_READING);
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) == 16 + 12 + 2);
    CHECK(reads_match(&fx, frame, 0) && reads_match(&fx, frame, 1) && fx.bus.conflicts == 0);
}

static void refuses_wiring_that_cannot_work(void)
{
    fixture_wire(&fx, SIM_LIS3MDL, 4);
    fx.slots[2].mux_channel = 0; /* 0x1C twice on channel 0 */
    CHECK(mh_bracket_begin(&fx.bracket, 100, 0) == MH_EARG);
    fixture_wire(&fx, SIM_LIS3MDL, 4);
    fx.slots[3].mux_channel = -1; /* 0x1E wired directly while 0x1E parts sit behind the mux */
    CHECK(mh_bracket_begin(&fx.bracket, 100, 0) == MH_EARG);
    fixture_wire(&fx, SIM_LIS3MDL, 4);
    fx.bracket.mux = 0;
    CHECK(mh_bracket_begin(&fx.bracket, 100, 0) == MH_EARG);
    fixture_wire(&fx, SIM_LIS3MDL, 4);
    fx.bracket.n = 0;
    CHECK(mh_bracket_begin(&fx.bracket, 100, 0) == MH_EARG);
    fixture_wire(&fx, SIM_LIS3MDL, 4);
    CHECK(mh_bracket_begin(&fx.bracket, 24, 0) == MH_EARG);
    CHECK(mh_bracket_begin(&fx.bracket, 1001, 0) == MH_EARG);
    CHECK(mh_bracket_begin(&fx.bracket, 100, 4) == MH_EARG);
    fixture_wire(&fx, SIM_LSM303D, 4);
    CHECK(mh_bracket_begin(&fx.bracket, 101, 0) == MH_EARG); /* the LSM303D's limit */
    /* 32 sensors: ids of 14 bytes make a sensor-info record longer than one attribute */
    fixture_wire(&fx, SIM_LIS3MDL, 32);
    for (int i = 0; i < 32; i++)
        snprintf(fx.slots[i].id, sizeof fx.slots[i].id, "sensor-%07d", i);
    CHECK(mh_bracket_begin(&fx.bracket, 25, 0) == MH_EARG);
    CHECK(fx.bus.transactions == 0); /* refused before touching the bus */
    for (int i = 0; i < 32; i++)
        snprintf(fx.slots[i].id, sizeof fx.slots[i].id, "sensor-%06d", i); /* 13 bytes */
    CHECK(mh_bracket_begin(&fx.bracket, 25, 0) == 32);
}

static void every_sensor_in_every_frame(void)
{
    CHECK(fixture_start(&fx, SIM_LIS3MDL, 8, 100, 1) == 8);
    fixture_fields(&fx, 40);
    fx.parts[5].field_ut[1] = -5000; /* beyond ±800 µT: the part's -32768 is sent saturated */
    uint8_t frame[MH_MAX_FRAME];
    CHECK(mh_bracket_sample(&fx.bracket, 123, frame, sizeof frame) == 0); /* not streaming */
    fx.bracket.streaming = true;
    CHECK(mh_bracket_sample(&fx.bracket, 456, frame, sizeof frame) == 16 + 48 + 2);
    CHECK(seq_of(frame) == 2 && (frame[1] & MH_FLAG_STREAM_START)); /* 0: warm-up, 1: unsent */
    for (int i = 0; i < 8; i++)
        CHECK(reads_match(&fx, frame, i));
    CHECK(count_at(frame, 5, 1) == -MH_SATURATED);
    /* not delivered (the radio's queue was full): the next frame still says stream start */
    CHECK(mh_bracket_sample(&fx.bracket, 789, frame, sizeof frame) > 0);
    CHECK(seq_of(frame) == 3 && (frame[1] & MH_FLAG_STREAM_START));
    mh_bracket_delivered(&fx.bracket);
    CHECK(mh_bracket_sample(&fx.bracket, 999, frame, sizeof frame) > 0);
    CHECK(seq_of(frame) == 4 && !(frame[1] & MH_FLAG_STREAM_START));
}

/* All sensors are read in one burst: the bus time of a tick, counted by the simulated bus,
 * stays within what the rate check assumed, so any supported rate leaves 20 % spare. */
static void one_instant_within_the_bus_budget(void)
{
    CHECK(fixture_start(&fx, SIM_LIS3MDL, 8, 100, 0) == 8);
    fx.bracket.streaming = true;
    uint8_t frame[MH_MAX_FRAME];
    double before = sim_bus_time_us(&fx.bus);
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) > 0);
    double spread = sim_bus_time_us(&fx.bus) - before;
    CHECK(spread < 2000); /* 8 sensors at 400 kHz: about 1.7 ms */
    CHECK(mh_bracket_rate_supported(&fx.bracket, 450));
    CHECK(!mh_bracket_rate_supported(&fx.bracket, 500));
    CHECK(spread * 450 <= 0.8e6);
    fx.bracket.n = 4;
    CHECK(mh_bracket_rate_supported(&fx.bracket, 900) && !mh_bracket_rate_supported(&fx.bracket, 1000));
}

static void scheduler_keeps_time(void)
{
    CHECK(fixture_start(&fx, SIM_LIS3MDL, 4, 300, 0) == 4); /* the warm-up tick was seq 0 */
    fx.bracket.streaming = true;
    uint8_t frame[MH_MAX_FRAME];
    uint32_t start = 0xFFFF0000u; /* the device clock wraps during the test */
    CHECK(mh_bracket_poll(&fx.bracket, start, frame, sizeof frame) > 0);
    CHECK(mh_bracket_poll(&fx.bracket, start + 1000, frame, sizeof frame) == 0);
    for (uint32_t tick = 1; tick <= 300; tick++) {
        uint32_t due = mh_bracket_next_us(&fx.bracket);
        CHECK(mh_bracket_poll(&fx.bracket, due - 1, frame, sizeof frame) == 0);
        CHECK(mh_bracket_poll(&fx.bracket, due, frame, sizeof frame) > 0);
        CHECK(seq_of(frame) == tick + 1);
    }
    CHECK(mh_bracket_next_us(&fx.bracket) - start == 1000000u + 1000000u / 300); /* no drift: 301 ticks */
    uint32_t due = mh_bracket_next_us(&fx.bracket);
    CHECK(mh_bracket_poll(&fx.bracket, due + 2 * 3333 + 100, frame, sizeof frame) > 0);
    CHECK(seq_of(frame) == 304 && fx.bracket.missed_ticks == 2); /* two ticks lost */
    CHECK(mh_bracket_poll(&fx.bracket, mh_bracket_next_us(&fx.bracket), frame, sizeof frame) > 0);
    CHECK(seq_of(frame) == 305 && fx.bracket.missed_ticks == 2);
}

/* Ten periods late at 600 Hz (a period of 1666.67 µs): exactly ten ticks lost, and the next
 * tick on time; a faster rate set while running starts its ticks afresh, losing none. */
static void late_loops_and_rate_changes(void)
{
    CHECK(fixture_start(&fx, SIM_LIS3MDL, 4, 600, 0) == 4);
    fx.bracket.streaming = true;
    uint8_t frame[MH_MAX_FRAME], reply[8];
    uint32_t t = 5000;
    CHECK(mh_bracket_poll(&fx.bracket, t, frame, sizeof frame) > 0 && seq_of(frame) == 1);
    for (int k = 0; k < 7; k++) /* a few ticks so the clock's fraction is not at zero */
        CHECK(mh_bracket_poll(&fx.bracket, mh_bracket_next_us(&fx.bracket), frame, sizeof frame) > 0);
    uint32_t due = mh_bracket_next_us(&fx.bracket);
    CHECK(mh_bracket_poll(&fx.bracket, due + 16667 + 50, frame, sizeof frame) > 0);
    CHECK(seq_of(frame) == 19 && fx.bracket.missed_ticks == 10);
    CHECK(mh_bracket_next_us(&fx.bracket) - due > 16667 && mh_bracket_next_us(&fx.bracket) - due <= 16667 + 1667);
    CHECK(mh_bracket_poll(&fx.bracket, mh_bracket_next_us(&fx.bracket), frame, sizeof frame) > 0);
    CHECK(seq_of(frame) == 20 && fx.bracket.missed_ticks == 10);

    CHECK(fixture_start(&fx, SIM_LIS3MDL, 4, 25, 0) == 4);
    fx.bracket.streaming = true;
    CHECK(mh_bracket_poll(&fx.bracket, 1000, frame, sizeof frame) > 0 && seq_of(frame) == 1);
    CHECK(mh_bracket_command(&fx.bracket, (const uint8_t[]){0x03, 100, 0}, 3, reply, 8) == 4);
    CHECK(reply[1] == MH_STATUS_OK);
    CHECK(mh_bracket_poll(&fx.bracket, 11000, frame, sizeof frame) > 0 && seq_of(frame) == 2);
    CHECK(mh_bracket_poll(&fx.bracket, 20999, frame, sizeof frame) == 0);
    CHECK(mh_bracket_poll(&fx.bracket, 21000, frame, sizeof frame) > 0 && seq_of(frame) == 3);
    CHECK(fx.bracket.missed_ticks == 0);
}

static void a_sensor_that_stops_answering(void)
{
    CHECK(fixture_start(&fx, SIM_LIS3MDL, 4, 100, 1) == 4);
    fixture_fields(&fx, 25);
    fx.bracket.streaming = true;
    uint8_t frame[MH_MAX_FRAME];
    fx.parts[2].dead = true;
    for (int tick = 0; tick < 5; tick++) {
        CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) > 0);
        CHECK(reads_match(&fx, frame, 0) && reads_match(&fx, frame, 1) && reads_match(&fx, frame, 3));
        for (int k = 0; k < 3; k++)
            CHECK(count_at(frame, 2, k) == MH_NO_READING);
    }
    CHECK(fx.slots[2].errors >= MH_FAILURES_BEFORE_BACKOFF && !fx.slots[2].online);
    uint32_t tries = fx.parts[2].transactions;
    /* it comes back power-cycled: registers at reset, not converting */
    sim_part_init(&fx.parts[2], SIM_LIS3MDL, fx.slots[2].address, fx.slots[2].mux_channel);
    fixture_fields(&fx, 25);
    int ticks = 0;
    do {
        CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) > 0);
        ticks++;
    } while (count_at(frame, 2, 0) == MH_NO_READING && ticks < 100);
    /* backed off, brought up again, one tick for its first conversion */
    CHECK(ticks <= MH_RETRY_TICKS + 2 && tries > 0);
    CHECK(reads_match(&fx, frame, 2) && sim_part_continuous(&fx.parts[2]));
    CHECK(sim_part_odr_hz(&fx.parts[2]) >= 100 && fabs(sim_part_scale_ut(&fx.parts[2]) - 100.0 / 3421) < 1e-9);
}

static void a_bus_error_in_the_middle_of_a_read(void)
{
    CHECK(fixture_start(&fx, SIM_LIS3MDL, 4, 100, 0) == 4);
    fixture_fields(&fx, -60);
    fx.bracket.streaming = true;
    uint8_t frame[MH_MAX_FRAME];
    sim_bus_break(&fx.bus, 1, 3, false); /* the second read breaks after 3 of its 7 bytes */
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) > 0);
    CHECK(reads_match(&fx, frame, 0) && reads_match(&fx, frame, 2) && reads_match(&fx, frame, 3));
    CHECK(count_at(frame, 1, 0) == MH_NO_READING && count_at(frame, 1, 2) == MH_NO_READING);
    CHECK(fx.bracket.bus_recoveries == 1);
    /* next tick: configured afresh (it may have reset), the tick after: read again */
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) > 0);
    CHECK(reads_match(&fx, frame, 0) && count_at(frame, 1, 0) == MH_NO_READING);
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) > 0);
    for (int i = 0; i < 4; i++)
        CHECK(reads_match(&fx, frame, i));
    sim_bus_break(&fx.bus, 0, 0, true); /* a bus that stays stuck until recovered */
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) > 0);
    CHECK(count_at(frame, 0, 0) == MH_NO_READING && fx.bus.recoveries >= 2);
    CHECK(reads_match(&fx, frame, 1) && reads_match(&fx, frame, 3));
    for (int k = 0; k < 2; k++)
        CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) > 0);
    for (int i = 0; i < 4; i++)
        CHECK(reads_match(&fx, frame, i));
}

static bool imu_read(void *ctx, float q[4])
{
    const float *src = ctx;
    if (src == 0)
        return false;
    memcpy(q, src, 4 * sizeof *q);
    return true;
}

static void quaternion_from_the_imu(void)
{
    float q[4] = {0.7071f, 0.0f, 0.7071f, 0.0f};
    mh_imu imu = {q, imu_read, false};
    fixture_wire(&fx, SIM_LIS3MDL, 4);
    fx.bracket.imu = &imu;
    CHECK(mh_bracket_begin(&fx.bracket, 100, 0) == 4);
    fixture_warm(&fx);
    fx.bracket.streaming = true;
    uint8_t frame[MH_MAX_FRAME];
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) == 16 + 24 + 8 + 2);
    CHECK((frame[1] & 3) == MH_FLAG_QUATERNION && (int16_t)mh_get_u16(frame + 40) == 11585);
    imu.f32 = true;
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) == 16 + 24 + 16 + 2);
    imu.ctx = 0; /* no orientation ready: the frame goes without one */
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) == 16 + 24 + 2 && (frame[1] & 3) == 0);
}

void run_bracket_tests(void)
{
    RUN(identical_parts_behind_the_mux);
    RUN(plain_addressing_without_a_mux);
    RUN(refuses_wiring_that_cannot_work);
    RUN(every_sensor_in_every_frame);
    RUN(one_instant_within_the_bus_budget);
    RUN(scheduler_keeps_time);
    RUN(late_loops_and_rate_changes);
    RUN(a_sensor_that_stops_answering);
    RUN(a_bus_error_in_the_middle_of_a_read);
    RUN(quaternion_from_the_imu);
}
