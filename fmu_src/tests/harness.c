#include "harness.h"

#include "variables3.h"

#include <stdlib.h>
#include <string.h>

int test_failures = 0;
int logged_errors = 0;
char last_message[1024] = "";

void fmi2_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                 fmi2String message, ...) {
    (void)env;
    (void)name;
    (void)category;
    if (status == fmi2Error) logged_errors++;
    snprintf(last_message, sizeof last_message, "%s", message ? message : "(null)");
    if (getenv("WALLMO_TEST_VERBOSE")) fprintf(stderr, "  [fmi2 %d] %s\n", (int)status, last_message);
}

void fmi3_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    (void)category;
    if (status == fmi3Error) logged_errors++;
    snprintf(last_message, sizeof last_message, "%s", message ? message : "(null)");
    if (getenv("WALLMO_TEST_VERBOSE")) fprintf(stderr, "  [fmi3 %d] %s\n", (int)status, last_message);
}

void fmi2_quiet_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                       fmi2String message, ...) {
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    (void)message;
}

void fmi3_quiet_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    (void)status;
    (void)category;
    (void)message;
}

const fmi2CallbackFunctions fmi2_callbacks = {fmi2_logger, calloc, free, NULL, NULL};
const fmi2CallbackFunctions fmi2_quiet_callbacks = {fmi2_quiet_logger, calloc, free, NULL, NULL};

const char *wallmo_token(void) {
    static char token[WM_GUID_SIZE];
    if (!token[0]) wm_guid(token);
    return token;
}

const char *wallmo_token3(void) {
    static char token[WM_GUID_SIZE];
    if (!token[0]) wm3_token(WM3_ARRAYS, token);
    return token;
}

size_t wallmo_refs3(unsigned row, fmi3ValueReference refs[3]) {
    const size_t n = WM3_ARRAYS ? 1 : 3;
    for (size_t i = 0; i < n; i++) refs[i] = row + (unsigned)i;
    return n;
}

int test_report(const char *name) {
    if (test_failures) {
        fprintf(stderr, "%s: %d check(s) failed\n", name, test_failures);
        return 1;
    }
    printf("%s: all checks passed\n", name);
    return 0;
}
