/* Register models: LSM303D (DocID023312) and LIS3MDL (DocID024204). */
#include <math.h>
#include <string.h>

#include "sim.h"

void sim_part_init(sim_part *part, sim_kind kind, uint8_t address, int8_t channel)
{
    memset(part, 0, sizeof *part);
    part->kind = kind;
    part->address = address;
    part->channel = channel;
    if (kind == SIM_LSM303D) {
        part->regs[0x0F] = 0x49; /* WHO_AM_I */
        part->regs[0x20] = 0x07; /* CTRL1 */
        part->regs[0x24] = 0x18; /* CTRL5: M_ODR 6.25 Hz */
        part->regs[0x25] = 0x20; /* CTRL6: ±4 gauss */
        part->regs[0x26] = 0x02; /* CTRL7: MD = 10, power-down */
    } else {
        part->regs[0x0F] = 0x3D; /* WHO_AM_I */
        part->regs[0x20] = 0x10; /* CTRL_REG1: 10 Hz */
        part->regs[0x22] = 0x03; /* CTRL_REG3: MD = 11, power-down */
    }
}

double sim_part_odr_hz(const sim_part *part)
{
    if (part->kind == SIM_LSM303D) {
        static const double odr[8] = {3.125, 6.25, 12.5, 25, 50, 100, 0, 0};
        return odr[(part->regs[0x24] >> 2) & 7];
    }
    uint8_t reg1 = part->regs[0x20];
    if (reg1 & 0x02) { /* FAST_ODR: the rate follows the X/Y operating mode */
        static const double fast[4] = {1000, 560, 300, 155};
        return fast[(reg1 >> 5) & 3];
    }
    static const double slow[8] = {0.625, 1.25, 2.5, 5, 10, 20, 40, 80};
    return slow[(reg1 >> 2) & 7];
}

double sim_part_scale_ut(const sim_part *part)
{
    if (part->kind == SIM_LSM303D) {
        static const double mgauss_per_lsb[4] = {0.080, 0.160, 0.320, 0.479};
        return 0.1 * mgauss_per_lsb[(part->regs[0x25] >> 5) & 3];
    }
    static const double lsb_per_gauss[4] = {6842, 3421, 2281, 1711};
    return 100.0 / lsb_per_gauss[(part->regs[0x21] >> 5) & 3];
}

bool sim_part_continuous(const sim_part *part)
{
    return part->kind == SIM_LSM303D ? (part->regs[0x26] & 3) == 0 : (part->regs[0x22] & 3) == 0;
}

bool sim_part_modes_agree(const sim_part *part)
{
    return part->kind != SIM_LIS3MDL || ((part->regs[0x20] >> 5) & 3) == ((part->regs[0x23] >> 2) & 3);
}

void sim_part_counts(const sim_part *part, int16_t counts[3])
{
    double scale = sim_part_scale_ut(part);
    for (int k = 0; k < 3; k++) {
        double c = round(part->field_ut[k] / scale);
        counts[k] = (int16_t)(c > 32767 ? 32767 : c < -32768 ? -32768 : c);
    }
}

/* Output registers refreshed from the field when converting; a powered-down part keeps its
 * old (reset: zero) output. */
void sim_part_refresh(sim_part *part);
void sim_part_refresh(sim_part *part)
{
    if (!sim_part_continuous(part))
        return;
    int16_t counts[3];
    sim_part_counts(part, counts);
    uint8_t out = part->kind == SIM_LSM303D ? 0x08 : 0x28;
    for (int k = 0; k < 3; k++) {
        part->regs[out + 2 * k] = (uint8_t)((uint16_t)counts[k] & 0xFF);
        part->regs[out + 2 * k + 1] = (uint8_t)((uint16_t)counts[k] >> 8);
    }
}
