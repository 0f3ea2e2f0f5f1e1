#include "check.h"

int check_failures = 0;

void check_fail(const char *file, int line, const char *what)
{
    check_failures++;
    printf("%s:%d: check failed: %s\n", file, line, what);
}

int main(void)
{
    run_frame_tests();
    run_driver_tests();
    run_bracket_tests();
    run_control_tests();
    if (check_failures) {
        printf("%d check(s) failed\n", check_failures);
        return 1;
    }
    printf("all firmware host tests passed\n");
    return 0;
}
