// Wiring of one bracket build: which part, which pins, which sensors on which mux channel.
// Edit this file for another bracket; the sensor order is the frame order and must match
// the rig file's "sensors" list (firmware/README.md, "Wiring").
#pragma once

#include <stdint.h>

#define MH_MODEL "MagHand bracket nRF52840"
#define MH_FIRMWARE_REV "1.0.0"

// The part on this bracket: mh_lis3mdl (current) or mh_lsm303d (the thesis').
#define MH_PART mh_lis3mdl
#define MH_DEFAULT_RATE_HZ 100
#define MH_DEFAULT_RANGE 0   // LIS3MDL ±400 µT
#define MH_I2C_HZ 400000

// CD74HC4067 select lines S0..S3 and its active-low EN, on Arduino pin numbers.
static const uint8_t MH_MUX_SELECT[4] = {5, 6, 9, 10};
#define MH_MUX_ENABLE 11

// Eight sensors, two per mux channel (SA1 low = 0x1C, high = 0x1E): the 4 × 2 bracket of the
// default rig, a front row (s0..s3, index to pinky) and a back row 20 mm nearer the wrist.
struct BracketSensor {
    uint8_t address;
    int8_t channel;
    const char *id;
};
static const BracketSensor MH_SENSORS[] = {
    {0x1C, 0, "s0"}, {0x1C, 1, "s1"}, {0x1C, 2, "s2"}, {0x1C, 3, "s3"},
    {0x1E, 0, "s0b"}, {0x1E, 1, "s1b"}, {0x1E, 2, "s2b"}, {0x1E, 3, "s3b"},
};
