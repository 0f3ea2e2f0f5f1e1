/* The wire format of docs/protocol.md, version 1: data frames, the sensor-info record and
 * control replies, all little-endian, with CRC-16/CCITT-FALSE. */
#ifndef MH_FRAME_H
#define MH_FRAME_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define MH_MAGIC_VERSION 0xA1
#define MH_FLAG_QUATERNION 0x01
#define MH_FLAG_QUATERNION_F32 0x02
#define MH_FLAG_STREAM_START 0x04
#define MH_MAX_SENSORS 32
#define MH_NO_READING (-32768)
#define MH_SATURATED 32767
#define MH_FRAME_HEADER 16
#define MH_MAX_FRAME (MH_FRAME_HEADER + 6 * MH_MAX_SENSORS + 16 + 2) /* 226 bytes */
#define MH_MAX_ID 31

typedef enum {
    MH_QUAT_NONE = 0,
    MH_QUAT_Q14 = 1, /* int16, value / 16384 */
    MH_QUAT_F32 = 2
} mh_quat_kind;

typedef struct mh_frame {
    uint32_t seq;
    uint32_t t_us;
    uint8_t n;             /* sensors, 1..32 */
    uint8_t range_code;
    float scale_ut;        /* µT per count, finite and > 0 */
    bool stream_start;
    const int16_t *counts; /* n × 3, sensor-major; MH_NO_READING = the sensor did not answer */
    mh_quat_kind quat_kind;
    float quat[4];         /* qw, qx, qy, qz */
} mh_frame;

/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final XOR). */
uint16_t mh_crc16(const uint8_t *data, size_t n);

/* Bytes of a frame with n sensors and this quaternion. */
size_t mh_frame_size(uint8_t n, mh_quat_kind quat_kind);

/* Pack a frame into out; its length, or 0 when it does not fit cap or n / scale are out of
 * range. */
size_t mh_pack_frame(const mh_frame *frame, uint8_t *out, size_t cap);

/* Little-endian writers; each returns the pointer past what it wrote. */
uint8_t *mh_put_u16(uint8_t *p, uint16_t v);
uint8_t *mh_put_u32(uint8_t *p, uint32_t v);
uint8_t *mh_put_f32(uint8_t *p, float v);
uint16_t mh_get_u16(const uint8_t *p);

#endif
