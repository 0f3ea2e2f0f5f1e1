#include "mh_frame.h"

uint16_t mh_crc16(const uint8_t *data, size_t n)
{
    uint16_t crc = 0xFFFF;
    for (size_t i = 0; i < n; i++) {
        crc ^= (uint16_t)(data[i] << 8);
        for (int bit = 0; bit < 8; bit++)
            crc = (uint16_t)((crc & 0x8000) ? ((crc << 1) ^ 0x1021) : (crc << 1));
    }
    return crc;
}

uint8_t *mh_put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    return p + 2;
}

uint8_t *mh_put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (uint8_t)(v >> (8 * i));
    return p + 4;
}

uint8_t *mh_put_f32(uint8_t *p, float v)
{
    union { float f; uint32_t u; } bits = {.f = v}; /* IEEE 754 binary32 on both targets */
    return mh_put_u32(p, bits.u);
}

uint16_t mh_get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

size_t mh_frame_size(uint8_t n, mh_quat_kind quat_kind)
{
    size_t quat = quat_kind == MH_QUAT_F32 ? 16u : quat_kind == MH_QUAT_Q14 ? 8u : 0u;
    return MH_FRAME_HEADER + 6u * n + quat + 2u;
}

static int16_t q14(float v)
{
    float scaled = v * 16384.0f;
    if (!(scaled == scaled))
        return 0; /* NaN: callers send finite quaternions only */
    if (scaled >= 32767.0f)
        return 32767;
    if (scaled <= -32768.0f)
        return -32768;
    return (int16_t)(scaled < 0 ? scaled - 0.5f : scaled + 0.5f);
}

size_t mh_pack_frame(const mh_frame *frame, uint8_t *out, size_t cap)
{
    size_t size = mh_frame_size(frame->n, frame->quat_kind);
    if (frame->n < 1 || frame->n > MH_MAX_SENSORS || size > cap
        || !(frame->scale_ut > 0.0f && frame->scale_ut < 1e30f))
        return 0;
    uint8_t flags = frame->stream_start ? MH_FLAG_STREAM_START : 0;
    if (frame->quat_kind != MH_QUAT_NONE)
        flags |= MH_FLAG_QUATERNION;
    if (frame->quat_kind == MH_QUAT_F32)
        flags |= MH_FLAG_QUATERNION_F32;
    uint8_t *p = out;
    *p++ = MH_MAGIC_VERSION;
    *p++ = flags;
    p = mh_put_u32(p, frame->seq);
    p = mh_put_u32(p, frame->t_us);
    *p++ = frame->n;
    *p++ = frame->range_code;
    p = mh_put_f32(p, frame->scale_ut);
    for (unsigned i = 0; i < 3u * frame->n; i++)
        p = mh_put_u16(p, (uint16_t)frame->counts[i]);
    for (int i = 0; i < 4 && frame->quat_kind == MH_QUAT_Q14; i++)
        p = mh_put_u16(p, (uint16_t)q14(frame->quat[i]));
    for (int i = 0; i < 4 && frame->quat_kind == MH_QUAT_F32; i++)
        p = mh_put_f32(p, frame->quat[i]);
    mh_put_u16(p, mh_crc16(out, size - 2));
    return size;
}
