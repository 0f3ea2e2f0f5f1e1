/* The simulated bus: routes each transaction to the parts whose clock is connected, charges
 * its bits to the bus clock, and injects the faults a test asks for. */
#include <string.h>

#include "mh_mux.h"
#include "sim.h"

void sim_part_refresh(sim_part *part);

void sim_bus_init(sim_bus *bus, uint32_t bus_hz, const uint8_t mux_pins[4], uint8_t mux_enable)
{
    memset(bus, 0, sizeof *bus);
    bus->bus_hz = bus_hz;
    for (int i = 0; i < 4; i++)
        bus->mux_pins[i] = mux_pins ? mux_pins[i] : MH_PIN_NONE;
    bus->mux_enable = mux_enable;
    bus->pins[mux_enable] = true; /* EN pulled up: disabled until the firmware selects */
    bus->fail_in = -1;
}

void sim_bus_add(sim_bus *bus, sim_part *part)
{
    if (bus->n < SIM_MAX_PARTS)
        bus->parts[bus->n++] = part;
}

void sim_bus_break(sim_bus *bus, int n, size_t after, bool stuck)
{
    bus->fail_in = n;
    bus->fail_after = after;
    bus->stick = stuck;
}

double sim_bus_time_us(const sim_bus *bus)
{
    return (double)bus->bits * 1e6 / bus->bus_hz;
}

static bool mux_enabled(const sim_bus *bus)
{
    return bus->mux_enable == MH_PIN_NONE || !bus->pins[bus->mux_enable];
}

static int mux_channel(const sim_bus *bus)
{
    int channel = 0;
    for (int b = 0; b < 4; b++)
        channel |= (bus->pins[bus->mux_pins[b]] ? 1 : 0) << b;
    return channel;
}

/* The live parts that see this address with their clock connected; how many. */
static int route(sim_bus *bus, uint8_t address, sim_part **found)
{
    int n = 0;
    for (int i = 0; i < bus->n; i++) {
        sim_part *p = bus->parts[i];
        bool clocked = p->channel < 0
                       || (bus->mux_pins[0] != MH_PIN_NONE && mux_enabled(bus)
                           && mux_channel(bus) == p->channel);
        if (clocked && p->address == address && !p->dead)
            found[n++] = p;
    }
    if (n > 1)
        bus->conflicts++;
    for (int i = 0; i < n; i++)
        found[i]->transactions++;
    return n;
}

/* Whether this transaction is the injected break (or the bus is stuck): then only `allowed`
 * bytes of it get through. */
static bool broken(sim_bus *bus, size_t *allowed)
{
    bus->transactions++;
    if (bus->stuck) {
        *allowed = 0;
        return true;
    }
    if (bus->fail_in < 0)
        return false;
    if (bus->fail_in-- > 0)
        return false;
    *allowed = bus->fail_after;
    bus->stuck = bus->stick;
    return true;
}

static void write_regs(sim_part *p, const uint8_t *data, size_t n)
{
    if (n == 0)
        return;
    uint8_t reg = data[0] & 0x7F;
    bool increment = (data[0] & 0x80) != 0;
    for (size_t i = 1; i < n; i++) {
        if (reg != 0x0F) /* WHO_AM_I is read-only */
            p->regs[reg] = data[i];
        if (increment)
            reg = (uint8_t)((reg + 1) & 0x7F);
    }
}

static int sim_write(void *ctx, uint8_t address, const uint8_t *data, size_t n)
{
    sim_bus *bus = ctx;
    bus->bits += 9u * (1 + n) + 2;
    size_t allowed = n;
    bool fail = broken(bus, &allowed);
    sim_part *found[SIM_MAX_PARTS];
    int hits = fail && bus->stuck ? 0 : route(bus, address, found);
    for (int i = 0; i < hits; i++)
        write_regs(found[i], data, fail ? allowed : n);
    if (fail)
        return MH_EBUS;
    return hits ? MH_OK : MH_ENACK;
}

static int sim_write_read(void *ctx, uint8_t address, const uint8_t *w, size_t wn, uint8_t *r,
                          size_t rn)
{
    sim_bus *bus = ctx;
    bus->bits += 9u * (2 + wn + rn) + 3;
    size_t allowed = wn + rn;
    bool fail = broken(bus, &allowed);
    memset(r, 0xFF, rn); /* an idle, pulled-up SDA reads as ones */
    sim_part *found[SIM_MAX_PARTS];
    int hits = fail && bus->stuck ? 0 : route(bus, address, found);
    if (hits == 0)
        return fail ? MH_EBUS : MH_ENACK;
    uint8_t reg = wn > 0 ? w[0] & 0x7F : 0;
    bool increment = wn > 0 && (w[0] & 0x80) != 0;
    for (int i = 0; i < hits; i++)
        sim_part_refresh(found[i]);
    size_t got = fail ? (allowed > wn ? allowed - wn : 0) : rn;
    for (size_t k = 0; k < rn && k < got; k++) {
        uint8_t value = 0xFF;
        for (int i = 0; i < hits; i++)
            value &= found[i]->regs[reg]; /* open drain: two senders read as their AND */
        r[k] = value;
        if (increment)
            reg = (uint8_t)((reg + 1) & 0x7F);
    }
    return fail ? MH_EBUS : MH_OK;
}

static void sim_recover(void *ctx)
{
    sim_bus *bus = ctx;
    bus->bits += 9 + 2;
    bus->stuck = false;
    bus->recoveries++;
}

static void sim_gpio_write(void *ctx, uint8_t pin, bool high)
{
    sim_bus *bus = ctx;
    bool select = false;
    for (int b = 0; b < 4; b++)
        select = select || pin == bus->mux_pins[b];
    if (select && bus->pins[pin] != high && mux_enabled(bus))
        bus->edges_while_enabled++;
    bus->pins[pin] = high;
}

mh_i2c sim_bus_i2c(sim_bus *bus)
{
    mh_i2c i2c = {bus, sim_write, sim_write_read, sim_recover};
    return i2c;
}

mh_gpio sim_bus_gpio(sim_bus *bus)
{
    mh_gpio gpio = {bus, sim_gpio_write};
    return gpio;
}
