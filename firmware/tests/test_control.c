/* Control commands and the sensor-info record (docs/protocol.md, "Control", "Sensor info"). */
#include <math.h>
#include <string.h>

#include "check.h"
#include "fixture.h"

static fixture fx;

static size_t command(const uint8_t *cmd, size_t n, uint8_t *reply)
{
    return mh_bracket_command(&fx.bracket, cmd, n, reply, 16);
}

static float f32_at(const uint8_t *p)
{
    union { uint32_t u; float f; } bits = {.u = (uint32_t)p[0] | (uint32_t)p[1] << 8
                                                | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24};
    return bits.f;
}

static void start_stop_and_bad_commands(void)
{
    CHECK(fixture_start(&fx, SIM_LIS3MDL, 4, 100, 0) == 4);
    uint8_t r[16];
    CHECK(command((const uint8_t[]){0x01}, 1, r) == 2 && r[0] == 0x81 && r[1] == 0);
    CHECK(fx.bracket.streaming);
    CHECK(command((const uint8_t[]){0x02, 0x00}, 2, r) == 2 && r[0] == 0x82 && r[1] == 2);
    CHECK(fx.bracket.streaming); /* a failed command changes nothing */
    CHECK(command((const uint8_t[]){0x02}, 1, r) == 2 && r[1] == 0 && !fx.bracket.streaming);
    CHECK(command((const uint8_t[]){0x7F, 1}, 2, r) == 2 && r[0] == 0xFF && r[1] == 1);
    CHECK(command(0, 0, r) == 2 && r[0] == 0x80 && r[1] == 2);
    CHECK(mh_bracket_command(&fx.bracket, (const uint8_t[]){0x01}, 1, r, 6) == 0);
}

static void set_rate(void)
{
    CHECK(fixture_start(&fx, SIM_LIS3MDL, 4, 100, 0) == 4);
    uint8_t r[16];
    CHECK(command((const uint8_t[]){0x03, 0xF4, 0x01}, 3, r) == 4); /* 500 Hz */
    CHECK(r[0] == 0x83 && r[1] == 0 && mh_get_u16(r + 2) == 500 && fx.bracket.rate_hz == 500);
    for (int i = 0; i < 4; i++)
        CHECK(sim_part_odr_hz(&fx.parts[i]) >= 500 && sim_part_continuous(&fx.parts[i]));
    CHECK(command((const uint8_t[]){0x03, 0xD0, 0x07}, 3, r) == 4); /* 2000 Hz */
    CHECK(r[1] == 3 && mh_get_u16(r + 2) == 500);
    CHECK(command((const uint8_t[]){0x03, 0x10}, 2, r) == 4 && r[1] == 2);
    CHECK(command((const uint8_t[]){0x03, 0x18, 0x00}, 3, r) == 4 && r[1] == 3); /* 24 Hz */
    CHECK(fixture_start(&fx, SIM_LSM303D, 4, 50, 0) == 4);
    CHECK(command((const uint8_t[]){0x03, 0xC8, 0x00}, 3, r) == 4 && r[1] == 3); /* 200 Hz */
    CHECK(command((const uint8_t[]){0x03, 0x64, 0x00}, 3, r) == 4 && r[1] == 0);
    CHECK(sim_part_odr_hz(&fx.parts[3]) == 100);
}

static void set_range_and_roll_back(void)
{
    CHECK(fixture_start(&fx, SIM_LIS3MDL, 4, 100, 0) == 4);
    uint8_t r[16];
    CHECK(command((const uint8_t[]){0x04, 0x02}, 2, r) == 7);
    CHECK(r[0] == 0x84 && r[1] == 0 && r[2] == 2 && f32_at(r + 3) == 100.0f / 2281.0f);
    for (int i = 0; i < 4; i++)
        CHECK(fabs(sim_part_scale_ut(&fx.parts[i]) - 100.0 / 2281) < 1e-9);
    CHECK(command((const uint8_t[]){0x04, 0x07}, 2, r) == 7 && r[1] == 3 && r[2] == 2);
    /* a sensor that stops answering half-way: nothing changes, on any sensor */
    fx.parts[2].dead = true;
    CHECK(command((const uint8_t[]){0x04, 0x00}, 2, r) == 7);
    CHECK(r[1] == 4 && r[2] == 2 && fx.bracket.range_code == 2);
    for (int i = 0; i < 4; i++)
        CHECK(fabs(sim_part_scale_ut(&fx.parts[i]) - 100.0 / 2281) < 1e-9);
    CHECK(!fx.slots[2].online);
    fx.parts[2].dead = false;
    fx.parts[2].regs[0x21] = 0; /* as if it had reset */
    uint8_t frame[MH_MAX_FRAME];
    fx.bracket.streaming = true;
    CHECK(mh_bracket_sample(&fx.bracket, 0, frame, sizeof frame) > 0);
    CHECK(fx.slots[2].online && fabs(sim_part_scale_ut(&fx.parts[2]) - 100.0 / 2281) < 1e-9);
}

static void sensor_info_record(void)
{
    CHECK(fixture_start(&fx, SIM_LSM303D, 2, 50, 1) == 2);
    strcpy(fx.slots[1].id, "");
    uint8_t info[256];
    size_t size = mh_bracket_info(&fx.bracket, info, sizeof info);
    CHECK(size == 7 + 4 * 9 + (1 + 2) + 1);
    CHECK(info[0] == 1 && info[1] == 2 && info[2] == 1 && info[3] == 0 && mh_get_u16(info + 4) == 50);
    CHECK(info[6] == 4 && info[7] == 0 && f32_at(info + 8) == 200.0f && f32_at(info + 12) == 0.008f);
    CHECK(info[43] == 2 && memcmp(info + 44, "m0", 2) == 0 && info[46] == 0);
    CHECK(mh_bracket_info(&fx.bracket, info, size - 1) == 0);
}

void run_control_tests(void)
{
    RUN(start_stop_and_bad_commands);
    RUN(set_rate);
    RUN(set_range_and_roll_back);
    RUN(sensor_info_record);
}
