/* The C side of the shared test vectors. `vector_tool --golden` prints
 * vectors/protocol-v1.json; without arguments it answers lines on stdin for the Python suite:
 *   frame SEQ T_US CODE SCALE START QUAT N c... [q0 q1 q2 q3]   -> the packed frame, hex
 *       (QUAT 0 none, 1 Q14, 2 float32; N × 3 counts)
 *   bracket KIND N RATE RANGE      -> a simulated bracket begun (KIND lsm303d or lis3mdl);
 *                                     prints the number of sensors up
 *   command HEX                    -> the control reply, hex, for the bracket
 *   sample FX FY FZ                -> part i gets (FX + i, FY − i, FZ); the frame, hex
 *   info                           -> the sensor-info record, hex
 *   kill I                         -> part I stops answering
 *   disconnect                     -> the link dropped: streaming ends, as the board layer does */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fixture.h"

static fixture fx;

static void print_hex(const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; i++)
        printf("%02x", data[i]);
}

static size_t parse_hex(const char *text, uint8_t *out, size_t cap)
{
    size_t n = 0;
    unsigned byte;
    while (n < cap && sscanf(text + 2 * n, "%2x", &byte) == 1)
        out[n++] = (uint8_t)byte;
    return n;
}

static void answer(char *line)
{
    uint8_t out[512];
    char *word = strtok(line, " \n");
    if (word == 0)
        return;
    if (strcmp(word, "frame") == 0) {
        int16_t counts[3 * MH_MAX_SENSORS];
        mh_frame f;
        memset(&f, 0, sizeof f);
        f.seq = (uint32_t)strtoul(strtok(0, " "), 0, 10);
        f.t_us = (uint32_t)strtoul(strtok(0, " "), 0, 10);
        f.range_code = (uint8_t)atoi(strtok(0, " "));
        f.scale_ut = strtof(strtok(0, " "), 0);
        f.stream_start = atoi(strtok(0, " ")) != 0;
        f.quat_kind = (mh_quat_kind)atoi(strtok(0, " "));
        f.n = (uint8_t)atoi(strtok(0, " "));
        for (int i = 0; i < 3 * f.n && i < 3 * MH_MAX_SENSORS; i++)
            counts[i] = (int16_t)atoi(strtok(0, " "));
        for (int i = 0; i < 4 && f.quat_kind != MH_QUAT_NONE; i++)
            f.quat[i] = strtof(strtok(0, " "), 0);
        f.counts = counts;
        print_hex(out, mh_pack_frame(&f, out, sizeof out));
    } else if (strcmp(word, "bracket") == 0) {
        sim_kind kind = strcmp(strtok(0, " "), "lsm303d") == 0 ? SIM_LSM303D : SIM_LIS3MDL;
        uint8_t n = (uint8_t)atoi(strtok(0, " "));
        uint16_t rate = (uint16_t)atoi(strtok(0, " "));
        uint8_t range = (uint8_t)atoi(strtok(0, " \n"));
        printf("%d", fixture_start(&fx, kind, n, rate, range));
    } else if (strcmp(word, "command") == 0) {
        char *hex = strtok(0, " \n");
        uint8_t cmd[64];
        size_t n = hex ? parse_hex(hex, cmd, sizeof cmd) : 0;
        print_hex(out, mh_bracket_command(&fx.bracket, cmd, n, out, sizeof out));
    } else if (strcmp(word, "sample") == 0) {
        double field[3];
        for (int k = 0; k < 3; k++)
            field[k] = strtod(strtok(0, " \n"), 0);
        for (int i = 0; i < fx.bracket.n; i++) {
            fx.parts[i].field_ut[0] = field[0] + i;
            fx.parts[i].field_ut[1] = field[1] - i;
            fx.parts[i].field_ut[2] = field[2];
        }
        size_t n = mh_bracket_poll(&fx.bracket, mh_bracket_next_us(&fx.bracket), out, sizeof out);
        if (n > 0)
            mh_bracket_delivered(&fx.bracket); /* the pipe always takes it */
        print_hex(out, n);
    } else if (strcmp(word, "info") == 0) {
        print_hex(out, mh_bracket_info(&fx.bracket, out, sizeof out));
    } else if (strcmp(word, "disconnect") == 0) {
        fx.bracket.streaming = false;
    } else if (strcmp(word, "kill") == 0) {
        fx.parts[atoi(strtok(0, " \n"))].dead = true;
    }
}

/* The golden file: a fixed set of frames and control exchanges, one JSON object. */
static void golden(void)
{
    static char lines[][160] = {
        "frame 0 0 1 0.16 1 0 1 0 0 0",
        "frame 4294967295 4294967295 0 0.0146156 0 0 2 100 -200 32767 -32768 -32767 1",
        "frame 17 1234567 2 0.032 0 1 1 5 6 7 1 0 0 0",
        "frame 18 1254567 2 0.032 0 1 1 5 6 7 0.7071 0.7071 0 0",
        "frame 19 1274567 3 0.0479 0 2 1 -5 -6 -7 0.5 -0.5 0.5 -0.5",
    };
    printf("{\n  \"version\": 1,\n  \"frames\": [\n");
    size_t n = sizeof lines / sizeof lines[0];
    for (size_t i = 0; i < n; i++) {
        printf("    {\"input\": \"%s\", \"hex\": \"", lines[i] + 6);
        answer(lines[i]);
        printf("\"}%s\n", i + 1 < n ? "," : "");
    }
    printf("  ],\n");
    char setup[] = "bracket lis3mdl 4 100 0";
    printf("  \"bracket\": {\"kind\": \"lis3mdl\", \"sensors\": 4, \"rate_hz\": 100, "
           "\"range\": 0, \"up\": ");
    answer(setup);
    printf("},\n  \"info_hex\": \"");
    char info[] = "info";
    answer(info);
    printf("\",\n  \"commands\": [\n");
    static char commands[][40] = {"01", "02", "0300", "03f401", "03d007", "0402", "0409",
                                  "7f", "0100"};
    size_t m = sizeof commands / sizeof commands[0];
    for (size_t i = 0; i < m; i++) {
        char line[64];
        snprintf(line, sizeof line, "command %.40s", commands[i]);
        printf("    {\"command_hex\": \"%s\", \"reply_hex\": \"", commands[i]);
        answer(line);
        printf("\"}%s\n", i + 1 < m ? "," : "");
    }
    printf("  ]\n}\n");
}

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "--golden") == 0) {
        golden();
        return 0;
    }
    char line[4096];
    while (fgets(line, sizeof line, stdin) != 0) {
        answer(line);
        printf("\n");
        fflush(stdout);
    }
    return 0;
}
