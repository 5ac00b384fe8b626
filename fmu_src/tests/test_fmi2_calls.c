/* A C pass over the FMI 2.0 layer's bad calls (tests/test_fmi2_calls.py has them all), for the sanitizer build and
 * valgrind: wrong states, NULLs, unknown value references, NaN, bad steps, garbage FMU states. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "model.h"

static fmi2Component cs_stepping(void) {
    fmi2Component c = fmi2Instantiate("cs", fmi2CoSimulation, wallmo_token(), "", &fmi2_callbacks, false, false);
    CHECK(c);
    CHECK_STATUS(fmi2SetupExperiment(c, false, 0, 0, false, 0), fmi2OK);
    CHECK_STATUS(fmi2EnterInitializationMode(c), fmi2OK);
    CHECK_STATUS(fmi2ExitInitializationMode(c), fmi2OK);
    return c;
}

/* An allocator that counts what is not yet freed, to see that fmi2FreeInstance frees the FMU states left over. */
static long live_blocks = 0;
static void *counting_calloc(size_t n, size_t size) {
    void *p = calloc(n, size);
    if (p) live_blocks++;
    return p;
}
static void counting_free(void *p) {
    if (p) live_blocks--;
    free(p);
}

static fmi2Component cs_from(double start) {
    fmi2Component c = fmi2Instantiate("cs", fmi2CoSimulation, wallmo_token(), "", &fmi2_callbacks, false, false);
    CHECK(c);
    CHECK_STATUS(fmi2SetupExperiment(c, false, 0, start, false, 0), fmi2OK);
    CHECK_STATUS(fmi2EnterInitializationMode(c), fmi2OK);
    CHECK_STATUS(fmi2ExitInitializationMode(c), fmi2OK);
    return c;
}

/* The edge cases of adversarial use: communication points far from 0, steps that would run for minutes, results
 * that overflow, FMU states the importer never frees. */
static void adversarial(void) {
    fmi2Component c = cs_from(1.7e9);
    CHECK_STATUS(fmi2DoStep(c, 1.7e9, 1e-3, false), fmi2OK);
    CHECK_STATUS(fmi2DoStep(c, 1.7e9 - 1.0, 1e-3, false), fmi2Error);
    fmi2FreeInstance(c);
    c = cs_from(1e17);
    CHECK_STATUS(fmi2DoStep(c, 1e17, 1.0, false), fmi2Error);
    fmi2FreeInstance(c);
    c = cs_from(0.0);
    CHECK_STATUS(fmi2DoStep(c, 0.0, 1e4, false), fmi2Error);
    CHECK(strstr(last_message, "more than 1e+06 substeps") != NULL);
    fmi2FreeInstance(c);

    c = fmi2Instantiate("me", fmi2ModelExchange, wallmo_token(), "", &fmi2_callbacks, false, false);
    CHECK_STATUS(fmi2SetupExperiment(c, false, 0, 0, false, 0), fmi2OK);
    CHECK_STATUS(fmi2EnterInitializationMode(c), fmi2OK);
    CHECK_STATUS(fmi2ExitInitializationMode(c), fmi2OK);
    CHECK_STATUS(fmi2EnterContinuousTimeMode(c), fmi2OK);
    const fmi2ValueReference qd2 = VR_QD2, qdd2 = VR_QDD2;
    const double seed = 1e308;
    double dx[WM_NX], d = 0.0;
    CHECK_STATUS(fmi2GetDirectionalDerivative(c, &qdd2, 1, &qd2, 1, &seed, &d), fmi2Error);
    CHECK_STATUS(fmi2Reset(c), fmi2OK);
    CHECK_STATUS(fmi2SetupExperiment(c, false, 0, 0, false, 0), fmi2OK);
    CHECK_STATUS(fmi2EnterInitializationMode(c), fmi2OK);
    CHECK_STATUS(fmi2ExitInitializationMode(c), fmi2OK);
    CHECK_STATUS(fmi2EnterContinuousTimeMode(c), fmi2OK);
    const double fast[WM_NX] = {0.6, 0.9, 0.97, 1e200, 1e200, 1e200};
    CHECK_STATUS(fmi2SetContinuousStates(c, fast, WM_NX), fmi2OK);
    CHECK_STATUS(fmi2GetDerivatives(c, dx, WM_NX), fmi2Error);
    CHECK(strstr(last_message, "is not a finite number") != NULL);
    fmi2FreeInstance(c);

    const fmi2CallbackFunctions counting = {fmi2_logger, counting_calloc, counting_free, NULL, NULL};
    c = fmi2Instantiate("states", fmi2CoSimulation, wallmo_token(), "", &counting, false, false);
    fmi2FMUstate kept[100], freed = NULL;
    for (int i = 0; i < 100; i++) {
        kept[i] = NULL;
        CHECK_STATUS(fmi2GetFMUstate(c, &kept[i]), fmi2OK);
    }
    CHECK_STATUS(fmi2GetFMUstate(c, &freed), fmi2OK);
    CHECK_STATUS(fmi2FreeFMUstate(c, &kept[50]), fmi2OK);
    CHECK_STATUS(fmi2FreeFMUstate(c, &freed), fmi2OK);
    CHECK(live_blocks == 2 + 99); /* the instance, its name and the 99 states still held */
    fmi2FreeInstance(c);
    CHECK(live_blocks == 0);
}

int main(void) {
    adversarial();
    const fmi2ValueReference q = VR_Q1, tau = VR_TAU_CMD1, m1 = VR_M1, unknown = 9999;
    double v = 0.0;
    CHECK(!fmi2Instantiate("x", fmi2CoSimulation, "{wrong}", "", &fmi2_callbacks, false, false));
    CHECK(!fmi2Instantiate("", fmi2CoSimulation, wallmo_token(), "", &fmi2_callbacks, false, false));
    fmi2Component c = fmi2Instantiate("cs", fmi2CoSimulation, wallmo_token(), "", &fmi2_callbacks, false, false);
    CHECK_STATUS(fmi2DoStep(c, 0, 1e-3, false), fmi2Error);
    fmi2FreeInstance(c);
    c = cs_stepping();
    CHECK_STATUS(fmi2GetReal(c, NULL, 1, &v), fmi2Error);
    CHECK_STATUS(fmi2Reset(c), fmi2OK);
    CHECK_STATUS(fmi2GetReal(c, &unknown, 1, &v), fmi2Error);
    fmi2FreeInstance(c);
    c = cs_stepping();
    v = NAN;
    CHECK_STATUS(fmi2SetReal(c, &tau, 1, &v), fmi2Error);
    fmi2FreeInstance(c);
    c = cs_stepping();
    v = 3.0;
    CHECK_STATUS(fmi2SetReal(c, &m1, 1, &v), fmi2Error);
    fmi2FreeInstance(c);
    const double steps[] = {-1.0, 0.0, 1e300, NAN};
    for (size_t i = 0; i < 4; i++) {
        c = cs_stepping();
        CHECK_STATUS(fmi2DoStep(c, 0, steps[i], false), fmi2Error);
        fmi2FreeInstance(c);
    }
    c = cs_stepping();
    CHECK_STATUS(fmi2DoStep(c, 0, 1e-3, false), fmi2OK);
    CHECK_STATUS(fmi2DoStep(c, 0, 1e-3, false), fmi2Error);
    fmi2FreeInstance(c);
    c = cs_stepping();
    fmi2FMUstate s = NULL, t = NULL;
    CHECK_STATUS(fmi2GetFMUstate(c, &s), fmi2OK);
    size_t n = 0;
    CHECK_STATUS(fmi2SerializedFMUstateSize(c, s, &n), fmi2OK);
    fmi2Byte *bytes = (fmi2Byte *)malloc(n);
    CHECK_STATUS(fmi2SerializeFMUstate(c, s, bytes, n), fmi2OK);
    bytes[n - 1] ^= 1;
    CHECK_STATUS(fmi2DeSerializeFMUstate(c, bytes, n, &t), fmi2Error);
    CHECK_STATUS(fmi2Reset(c), fmi2OK);
    CHECK_STATUS(fmi2DeSerializeFMUstate(c, bytes, n / 2, &t), fmi2Error);
    CHECK_STATUS(fmi2Reset(c), fmi2OK);
    bytes[n - 1] ^= 1;
    CHECK_STATUS(fmi2DeSerializeFMUstate(c, bytes, n, &t), fmi2OK);
    CHECK_STATUS(fmi2SetFMUstate(c, t), fmi2OK);
    double x[3];
    CHECK_STATUS(fmi2GetReal(c, &q, 1, x), fmi2OK);
    CHECK_STATUS(fmi2FreeFMUstate(c, &s), fmi2OK);
    CHECK_STATUS(fmi2FreeFMUstate(c, &t), fmi2OK);
    free(bytes);
    fmi2FreeInstance(c);
    return test_report("test_fmi2_calls");
}
