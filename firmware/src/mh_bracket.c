#include "mh_bracket.h"

/* Route the clock to slot i (when it sits behind the mux). */
static void select_slot(mh_bracket *b, const mh_sensor_slot *s)
{
    if (b->mux != 0 && s->mux_channel >= 0)
        mh_mux_select(b->mux, (uint8_t)s->mux_channel);
}

/* Two slots answer at the same time when they share an address and a clock line: the same
 * mux channel, or either one wired directly. */
static bool clash(const mh_sensor_slot *a, const mh_sensor_slot *c)
{
    return a->address == c->address
           && (a->mux_channel < 0 || c->mux_channel < 0 || a->mux_channel == c->mux_channel);
}

static bool config_valid(const mh_bracket *b)
{
    if (b->driver == 0 || b->bus == 0 || b->sensors == 0 || b->n < 1 || b->n > MH_MAX_SENSORS
        || b->bus_hz == 0)
        return false;
    for (uint8_t i = 0; i < b->n; i++) {
        const mh_sensor_slot *s = &b->sensors[i];
        if (s->address > 0x7F || s->mux_channel >= MH_MUX_CHANNELS
            || (s->mux_channel >= 0 && b->mux == 0))
            return false;
        for (uint8_t j = 0; j < i; j++)
            if (clash(s, &b->sensors[j]))
                return false;
    }
    return true;
}

bool mh_bracket_rate_supported(const mh_bracket *b, uint16_t rate_hz)
{
    if (rate_hz < MH_MIN_RATE_HZ || rate_hz > MH_MAX_RATE_HZ || rate_hz > b->driver->max_rate_hz)
        return false;
    /* bits on the bus per tick (9 per byte, 2 for start and stop per transaction) */
    uint64_t bits = (uint64_t)b->n * (9u * b->driver->read_bytes + 4u);
    return bits * rate_hz * 10u <= (uint64_t)b->bus_hz * 8u;
}

static void set_period(mh_bracket *b, uint16_t rate_hz)
{
    b->rate_hz = rate_hz;
    b->clock_started = false; /* tick times are counted from a new origin at the new rate */
}

/* Device time of tick k: exact on average, whatever 1e6 mod rate is; wraps like the clock. */
static uint32_t tick_time(const mh_bracket *b, uint64_t k)
{
    return b->origin_us + (uint32_t)(k * 1000000u / b->rate_hz);
}

/* Whether device time t has reached `due` (modulo 2^32: within half the clock's period). */
static bool reached(uint32_t t, uint32_t due)
{
    return (int32_t)(t - due) >= 0;
}

/* Probe and configure slot i with the settings in use. */
static int bring_up(mh_bracket *b, mh_sensor_slot *s)
{
    select_slot(b, s);
    int rc = mh_driver_probe(b->driver, b->bus, s->address);
    if (rc == MH_OK)
        rc = b->driver->configure(b->bus, s->address, b->rate_hz, b->range_code);
    s->online = rc == MH_OK;
    s->fresh = s->online;
    return rc;
}

static void note_failure(mh_bracket *b, mh_sensor_slot *s, int rc)
{
    s->online = false;
    s->errors++;
    if (s->failures < 0xFF)
        s->failures++;
    s->retry_in = s->failures >= MH_FAILURES_BEFORE_BACKOFF ? MH_RETRY_TICKS : 0;
    if (rc == MH_EBUS && b->bus->recover != 0) {
        b->bus->recover(b->bus->ctx);
        b->bus_recoveries++;
    }
}

/* Bytes of a sensor id as sent: up to MH_MAX_ID, stopping at the terminator. */
static uint8_t id_length(const char *id)
{
    uint8_t len = 0;
    while (len < MH_MAX_ID && id[len] != '\0')
        len++;
    return len;
}

/* Bytes of the sensor-info record. */
static size_t info_size(const mh_bracket *b)
{
    size_t size = 7u + 9u * b->driver->n_ranges;
    for (uint8_t i = 0; i < b->n; i++)
        size += 1u + id_length(b->sensors[i].id);
    return size;
}

int mh_bracket_begin(mh_bracket *b, uint16_t rate_hz, uint8_t range_code)
{
    if (!config_valid(b) || !mh_bracket_rate_supported(b, rate_hz))
        return MH_EARG;
    const mh_range *range = mh_driver_range(b->driver, range_code);
    if (range == 0)
        return MH_EARG;
    if (info_size(b) > MH_MAX_INFO)
        return MH_EARG; /* more sensor ids than one attribute can carry */
    set_period(b, rate_hz);
    b->range_code = range_code;
    b->scale_ut = range->scale_ut;
    b->streaming = false;
    b->start_pending = true;
    b->seq = 0;
    b->missed_ticks = b->bus_recoveries = 0;
    int online = 0;
    for (uint8_t i = 0; i < b->n; i++) {
        mh_sensor_slot *s = &b->sensors[i];
        s->failures = 0;
        s->retry_in = 0;
        s->errors = 0;
        int rc = bring_up(b, s);
        if (rc == MH_OK)
            online++;
        else
            note_failure(b, s, rc);
    }
    return online;
}

/* One sensor's reading into xyz: MH_NO_READING when it is offline, was configured only now
 * (no conversion yet), or the read failed; a part's own -32768 (its negative limit) is kept
 * as saturated. */
static void read_slot(mh_bracket *b, mh_sensor_slot *s, int16_t xyz[3])
{
    xyz[0] = xyz[1] = xyz[2] = MH_NO_READING;
    if (!s->online) {
        if (s->retry_in > 0) {
            s->retry_in--;
            return;
        }
        int rc = bring_up(b, s);
        if (rc != MH_OK) {
            note_failure(b, s, rc);
            return;
        }
    }
    if (s->fresh) { /* a part just out of power-down still shows its reset output */
        s->fresh = false;
        return;
    }
    int16_t got[3];
    select_slot(b, s);
    int rc = mh_driver_read(b->driver, b->bus, s->address, got);
    if (rc != MH_OK) {
        note_failure(b, s, rc); /* partial data from a broken read is never used */
        return;
    }
    s->failures = 0;
    for (int k = 0; k < 3; k++)
        xyz[k] = got[k] == MH_NO_READING ? -MH_SATURATED : got[k];
}

/* An orientation with a NaN or infinite component is not sent (the protocol's are finite). */
static bool finite4(const float q[4])
{
    for (int i = 0; i < 4; i++)
        if (!(q[i] > -1e30f && q[i] < 1e30f))
            return false;
    return true;
}

size_t mh_bracket_sample(mh_bracket *b, uint32_t t_us, uint8_t *out, size_t cap)
{
    int16_t counts[3 * MH_MAX_SENSORS];
    for (uint8_t i = 0; i < b->n; i++)
        read_slot(b, &b->sensors[i], &counts[3 * i]);
    mh_frame frame = {
        .seq = b->seq++,
        .t_us = t_us,
        .n = b->n,
        .range_code = b->range_code,
        .scale_ut = b->scale_ut,
        .stream_start = b->start_pending,
        .counts = counts,
        .quat_kind = MH_QUAT_NONE,
    };
    if (b->imu != 0 && b->imu->read(b->imu->ctx, frame.quat) && finite4(frame.quat))
        frame.quat_kind = b->imu->f32 ? MH_QUAT_F32 : MH_QUAT_Q14;
    if (!b->streaming)
        return 0;
    return mh_pack_frame(&frame, out, cap);
}

void mh_bracket_delivered(mh_bracket *b)
{
    b->start_pending = false;
}

size_t mh_bracket_poll(mh_bracket *b, uint32_t now_us, uint8_t *out, size_t cap)
{
    if (b->rate_hz == 0)
        return 0; /* never begun */
    if (!b->clock_started) {
        b->clock_started = true;
        b->origin_us = now_us;
        b->ticks = 0;
    }
    if (!reached(now_us, tick_time(b, b->ticks)))
        return 0;
    /* ticks the loop came too late for: every tick after this one whose time has passed */
    uint64_t missed = (uint64_t)(now_us - tick_time(b, b->ticks)) * b->rate_hz / 1000000u;
    while (missed > 0 && !reached(now_us, tick_time(b, b->ticks + missed)))
        missed--;
    b->missed_ticks += (uint32_t)missed;
    b->seq += (uint32_t)missed;
    b->ticks += missed + 1;
    return mh_bracket_sample(b, now_us, out, cap);
}

uint32_t mh_bracket_next_us(const mh_bracket *b)
{
    return tick_time(b, b->ticks);
}

/* Apply rate and range to every online sensor; on a failure put back the old settings on the
 * sensors already changed and return the error. */
static int reconfigure(mh_bracket *b, uint16_t rate_hz, uint8_t range_code)
{
    for (uint8_t i = 0; i < b->n; i++) {
        mh_sensor_slot *s = &b->sensors[i];
        if (!s->online)
            continue; /* brought up with the settings in use when it answers again */
        select_slot(b, s);
        int rc = b->driver->configure(b->bus, s->address, rate_hz, range_code);
        if (rc != MH_OK) {
            note_failure(b, s, rc);
            for (uint8_t j = 0; j < i; j++) {
                mh_sensor_slot *done = &b->sensors[j];
                if (!done->online)
                    continue;
                select_slot(b, done);
                int back = b->driver->configure(b->bus, done->address, b->rate_hz, b->range_code);
                if (back != MH_OK)
                    note_failure(b, done, back); /* brought up with the old settings later */
            }
            return rc;
        }
    }
    return MH_OK;
}

static uint8_t set_rate(mh_bracket *b, uint16_t rate_hz)
{
    if (!mh_bracket_rate_supported(b, rate_hz))
        return MH_STATUS_NOT_SUPPORTED;
    if (reconfigure(b, rate_hz, b->range_code) != MH_OK)
        return MH_STATUS_NOT_POSSIBLE;
    set_period(b, rate_hz);
    return MH_STATUS_OK;
}

static uint8_t set_range(mh_bracket *b, uint8_t code)
{
    const mh_range *range = mh_driver_range(b->driver, code);
    if (range == 0)
        return MH_STATUS_NOT_SUPPORTED;
    if (reconfigure(b, b->rate_hz, code) != MH_OK)
        return MH_STATUS_NOT_POSSIBLE;
    b->range_code = code;
    b->scale_ut = range->scale_ut;
    return MH_STATUS_OK;
}

size_t mh_bracket_command(mh_bracket *b, const uint8_t *cmd, size_t n, uint8_t *reply,
                          size_t cap)
{
    if (cap < 7)
        return 0;
    uint8_t op = n > 0 ? cmd[0] : 0;
    reply[0] = (uint8_t)(op | 0x80);
    uint8_t *p = reply + 2;
    uint8_t status = MH_STATUS_OK;
    switch (op) {
    case MH_CMD_START:
    case MH_CMD_STOP:
        if (n != 1)
            status = MH_STATUS_WRONG_LENGTH;
        else
            b->streaming = op == MH_CMD_START;
        break;
    case MH_CMD_SET_RATE:
        status = n != 3 ? MH_STATUS_WRONG_LENGTH : set_rate(b, mh_get_u16(cmd + 1));
        p = mh_put_u16(p, b->rate_hz);
        break;
    case MH_CMD_SET_RANGE:
        status = n != 2 ? MH_STATUS_WRONG_LENGTH : set_range(b, cmd[1]);
        *p++ = b->range_code;
        p = mh_put_f32(p, b->scale_ut);
        break;
    default:
        status = n == 0 ? MH_STATUS_WRONG_LENGTH : MH_STATUS_UNKNOWN_COMMAND;
        break;
    }
    reply[1] = status;
    return (size_t)(p - reply);
}

size_t mh_bracket_info(const mh_bracket *b, uint8_t *out, size_t cap)
{
    size_t size = info_size(b);
    if (size > cap)
        return 0;
    uint8_t *p = out;
    *p++ = 1; /* info version */
    *p++ = b->n;
    *p++ = b->range_code;
    *p++ = b->imu != 0 ? 1 : 0;
    p = mh_put_u16(p, b->rate_hz);
    *p++ = b->driver->n_ranges;
    for (uint8_t r = 0; r < b->driver->n_ranges; r++) {
        *p++ = b->driver->ranges[r].code;
        p = mh_put_f32(p, b->driver->ranges[r].full_scale_ut);
        p = mh_put_f32(p, b->driver->ranges[r].scale_ut);
    }
    for (uint8_t i = 0; i < b->n; i++) {
        const char *id = b->sensors[i].id;
        uint8_t len = id_length(id);
        *p++ = len;
        for (uint8_t k = 0; k < len; k++)
            *p++ = (uint8_t)id[k];
    }
    return size;
}
