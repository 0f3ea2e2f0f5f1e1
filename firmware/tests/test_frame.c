/* Frame packing and CRC against docs/protocol.md's layout, byte by byte. */
#include <math.h>
#include <string.h>

#include "check.h"
#include "mh_frame.h"

static uint32_t u32_at(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static float f32_at(const uint8_t *p)
{
    union { uint32_t u; float f; } bits = {.u = u32_at(p)};
    return bits.f;
}

static void crc_check_value(void)
{
    CHECK(mh_crc16((const uint8_t *)"123456789", 9) == 0x29B1);
    CHECK(mh_crc16((const uint8_t *)"", 0) == 0xFFFF);
}

static void layout_without_quaternion(void)
{
    const int16_t counts[6] = {1, -2, 300, MH_NO_READING, 32767, -32767};
    mh_frame f = {.seq = 0x01020304u, .t_us = 0xA0B0C0D0u, .n = 2, .range_code = 1,
                  .scale_ut = 0.16f, .counts = counts};
    uint8_t out[MH_MAX_FRAME];
    size_t size = mh_pack_frame(&f, out, sizeof out);
    CHECK(size == 16 + 12 + 2);
    CHECK(out[0] == 0xA1 && out[1] == 0);
    CHECK(u32_at(out + 2) == 0x01020304u && u32_at(out + 6) == 0xA0B0C0D0u);
    CHECK(out[10] == 2 && out[11] == 1 && f32_at(out + 12) == 0.16f);
    for (int i = 0; i < 6; i++)
        CHECK((int16_t)(out[16 + 2 * i] | out[17 + 2 * i] << 8) == counts[i]);
    CHECK(mh_get_u16(out + size - 2) == mh_crc16(out, size - 2));
}

static void quaternions_and_flags(void)
{
    const int16_t counts[3] = {0, 0, 0};
    mh_frame f = {.n = 1, .scale_ut = 1.0f, .counts = counts, .quat_kind = MH_QUAT_Q14,
                  .quat = {0.5f, -1.0f, 2.5f, -0.25f}, .stream_start = true};
    uint8_t out[MH_MAX_FRAME];
    size_t size = mh_pack_frame(&f, out, sizeof out);
    CHECK(size == 16 + 6 + 8 + 2);
    CHECK(out[1] == (MH_FLAG_QUATERNION | MH_FLAG_STREAM_START));
    const int16_t q14[4] = {8192, -16384, 32767, -4096}; /* 2.5 clips at the int16 limit */
    for (int i = 0; i < 4; i++)
        CHECK((int16_t)mh_get_u16(out + 22 + 2 * i) == q14[i]);
    f.quat_kind = MH_QUAT_F32;
    f.stream_start = false;
    size = mh_pack_frame(&f, out, sizeof out);
    CHECK(size == 16 + 6 + 16 + 2 && out[1] == (MH_FLAG_QUATERNION | MH_FLAG_QUATERNION_F32));
    CHECK(f32_at(out + 22) == 0.5f && f32_at(out + 34) == -0.25f);
}

static void refuses_what_protocol_forbids(void)
{
    int16_t counts[3 * 33] = {0};
    uint8_t out[MH_MAX_FRAME + 8];
    mh_frame f = {.n = 32, .scale_ut = 0.1f, .counts = counts, .quat_kind = MH_QUAT_F32};
    CHECK(mh_pack_frame(&f, out, sizeof out) == MH_MAX_FRAME && MH_MAX_FRAME <= 244);
    CHECK(mh_pack_frame(&f, out, MH_MAX_FRAME - 1) == 0);
    f.n = 0;
    CHECK(mh_pack_frame(&f, out, sizeof out) == 0);
    f.n = 33;
    CHECK(mh_pack_frame(&f, out, sizeof out) == 0);
    f.n = 1;
    f.scale_ut = 0.0f;
    CHECK(mh_pack_frame(&f, out, sizeof out) == 0);
    f.scale_ut = NAN;
    CHECK(mh_pack_frame(&f, out, sizeof out) == 0);
    f.scale_ut = INFINITY;
    CHECK(mh_pack_frame(&f, out, sizeof out) == 0);
}

void run_frame_tests(void)
{
    RUN(crc_check_value);
    RUN(layout_without_quaternion);
    RUN(quaternions_and_flags);
    RUN(refuses_what_protocol_forbids);
}
