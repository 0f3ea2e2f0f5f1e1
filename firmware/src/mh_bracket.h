/* The bracket: its sensors on one bus, the scheduler that reads all of them for one instant
 * at the data rate, and the control commands and sensor-info record of docs/protocol.md.
 * The board layer calls mh_bracket_poll from its loop or timer and notifies what it returns. */
#ifndef MH_BRACKET_H
#define MH_BRACKET_H

#include "mh_frame.h"
#include "mh_mux.h"
#include "mh_sensor.h"

#define MH_MIN_RATE_HZ 25
/* ATT carries at most 512 bytes in one attribute: the sensor-info record must fit. */
#define MH_MAX_INFO 512
#define MH_MAX_RATE_HZ 1000
/* A sensor that failed this many reads in a row is tried again only every MH_RETRY_TICKS. */
#define MH_FAILURES_BEFORE_BACKOFF 3
#define MH_RETRY_TICKS 16

/* Control statuses (protocol.md, "Control"). */
enum {
    MH_STATUS_OK = 0,
    MH_STATUS_UNKNOWN_COMMAND = 1,
    MH_STATUS_WRONG_LENGTH = 2,
    MH_STATUS_NOT_SUPPORTED = 3,
    MH_STATUS_NOT_POSSIBLE = 4
};

enum { MH_CMD_START = 0x01, MH_CMD_STOP = 0x02, MH_CMD_SET_RATE = 0x03, MH_CMD_SET_RANGE = 0x04 };

typedef struct mh_sensor_slot {
    uint8_t address;
    int8_t mux_channel;      /* CD74HC4067 channel of its SCL, -1 when wired directly */
    char id[MH_MAX_ID + 1];  /* sent in the sensor info; "" means s<i> */
    /* kept by the bracket */
    bool online;             /* configured and answering */
    bool fresh;              /* just configured: its first conversion is not ready this tick */
    uint8_t failures;        /* failed reads in a row */
    uint16_t retry_in;       /* ticks to wait before trying again */
    uint32_t errors;         /* failed reads since power-up */
} mh_sensor_slot;

typedef struct mh_imu {
    void *ctx;
    bool (*read)(void *ctx, float q[4]); /* qw, qx, qy, qz; false when none is ready */
    bool f32;                            /* send float32 rather than Q14 */
} mh_imu;

typedef struct mh_bracket {
    /* set by the board before mh_bracket_begin */
    const mh_driver *driver;   /* one part type for all sensors: they share one range */
    const mh_i2c *bus;
    mh_mux *mux;               /* NULL: plain addressing only */
    mh_sensor_slot *sensors;
    uint8_t n;
    uint32_t bus_hz;           /* I2C clock, for the bus-time budget */
    const mh_imu *imu;         /* NULL: no IMU fitted */
    /* state */
    uint16_t rate_hz;
    uint8_t range_code;
    float scale_ut;
    bool streaming;
    bool start_pending;        /* no frame delivered since power-up */
    bool clock_started;        /* false: the next poll starts the tick clock */
    uint32_t seq;              /* of the next frame sampled */
    uint32_t origin_us;        /* device time of tick 0 at the current rate */
    uint64_t ticks;            /* ticks since origin_us */
    uint32_t missed_ticks;     /* ticks the loop came too late for (lost frames) */
    uint32_t bus_recoveries;
} mh_bracket;

/* Check the configuration (1..32 sensors, no two that answer one address at once, rate and
 * range supported, a sensor-info record within MH_MAX_INFO) and bring every sensor up. The number of sensors that answered, or MH_EARG
 * for a configuration that cannot work. Sensors that did not answer are retried while
 * sampling. */
int mh_bracket_begin(mh_bracket *b, uint16_t rate_hz, uint8_t range_code);

/* Whether the bracket can sample all its sensors at rate_hz: 25..1000 Hz, within the part's
 * fastest rate, and the reads fit 80 % of a period on the bus. */
bool mh_bracket_rate_supported(const mh_bracket *b, uint16_t rate_hz);

/* Call often with the device clock (µs, free-running, wrapping). When a tick is due, every
 * sensor is read; returns the frame's length in out when streaming, else 0. Ticks the loop
 * was too late for count as lost frames (the sequence number skips them). The clock restarts
 * at the first poll and after a rate change. */
size_t mh_bracket_poll(mh_bracket *b, uint32_t now_us, uint8_t *out, size_t cap);

/* The board layer handed the last frame to the radio. Until the first such frame, every
 * frame carries the stream-start flag: a receiver must see it once after a power-up, or it
 * would take the restarted sequence numbers for late frames. */
void mh_bracket_delivered(mh_bracket *b);

/* Device time the next tick is due (meaningful once a poll has started the clock). */
uint32_t mh_bracket_next_us(const mh_bracket *b);

/* Read every sensor now, stamped t_us, and pack the frame (the body of a tick). */
size_t mh_bracket_sample(mh_bracket *b, uint32_t t_us, uint8_t *out, size_t cap);

/* Handle a write to the control characteristic; the reply's length in reply (cap >= 7). */
size_t mh_bracket_command(mh_bracket *b, const uint8_t *cmd, size_t n, uint8_t *reply,
                          size_t cap);

/* The sensor-info record; its length, or 0 when it does not fit cap. */
size_t mh_bracket_info(const mh_bracket *b, uint8_t *out, size_t cap);

#endif
