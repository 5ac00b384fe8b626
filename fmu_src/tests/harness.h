/* Small helpers shared by the C tests of both FMI layers: loggers that count errors, checks that report the line. */
#ifndef WALLMO_TEST_HARNESS_H
#define WALLMO_TEST_HARNESS_H

#include <stdio.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

extern int test_failures;
/* Errors and messages seen by the loggers (per process; the thread test counts nothing). */
extern int logged_errors;
extern char last_message[1024];

#define CHECK(cond)                                                                     \
    do {                                                                                \
        if (!(cond)) {                                                                  \
            fprintf(stderr, "%s:%d: CHECK failed: %s (last message: %s)\n", __FILE__, __LINE__, #cond, \
                    last_message);                                                      \
            test_failures++;                                                            \
        }                                                                               \
    } while (0)

/* The status is `expected` and, for an error, exactly one more error was logged. */
#define CHECK_STATUS(call, expected)                                                    \
    do {                                                                                \
        const int before_ = logged_errors;                                              \
        const int got_ = (int)(call);                                                   \
        if (got_ != (int)(expected)) {                                                  \
            fprintf(stderr, "%s:%d: %s returned %d, expected %d (last message: %s)\n", __FILE__, __LINE__, #call, \
                    got_, (int)(expected), last_message);                               \
            test_failures++;                                                            \
        } else if ((expected) == 3 && logged_errors != before_ + 1) {                   \
            fprintf(stderr, "%s:%d: %s logged %d errors, expected 1\n", __FILE__, __LINE__, #call, \
                    logged_errors - before_);                                           \
            test_failures++;                                                            \
        }                                                                               \
    } while (0)

void fmi2_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                 fmi2String message, ...);
void fmi3_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message);
/* Loggers that print nothing and count nothing: for threads. */
void fmi2_quiet_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                       fmi2String message, ...);
void fmi3_quiet_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message);

extern const fmi2CallbackFunctions fmi2_callbacks;
extern const fmi2CallbackFunctions fmi2_quiet_callbacks;

/* The FMI 2.0 GUID, and the FMI 3.0 instantiation token of the build under test (WM3_ARRAYS: WallMo3's is the
 * GUID, WallMo3s's another hash of the table).  Compute both once before starting threads. */
const char *wallmo_token(void);
const char *wallmo_token3(void);

/* The FMI 3.0 value references of the three rows from `row` (q[1] .. q[3], tau_cmd[1] ..): one, the array, with
 * arrays; three without.  Returns how many were written. */
size_t wallmo_refs3(unsigned row, fmi3ValueReference refs[3]);

/* Value references by the table's ID. */
#include "variables.h"

int test_report(const char *name);

#endif
