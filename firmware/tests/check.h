/* A minimal test harness: CHECK stops the test at the first failed condition. */
#ifndef CHECK_H
#define CHECK_H

#include <stdio.h>

extern int check_failures;
void check_fail(const char *file, int line, const char *what);

#define CHECK(cond)                                      \
    do {                                                 \
        if (!(cond)) {                                   \
            check_fail(__FILE__, __LINE__, #cond);       \
            return;                                      \
        }                                                \
    } while (0)

#define RUN(test)                                        \
    do {                                                 \
        int before_ = check_failures;                    \
        test();                                          \
        printf("%s %s\n", check_failures == before_ ? "ok  " : "FAIL", #test); \
    } while (0)

void run_frame_tests(void);
void run_driver_tests(void);
void run_bracket_tests(void);
void run_control_tests(void);

#endif
