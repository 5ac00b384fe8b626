/* A C pass over the FMI 2.0 layer's bad calls (tests/test_fmi2_calls.py has them all), for the sanitizer build and
 * valgrind: wrong states, NULLs, unknown value references, NaN, bad steps, garbage FMU states. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"

static fmi2Component cs_stepping(void) {
    fmi2Component c = fmi2Instantiate("cs", fmi2CoSimulation, wallmo_token(), "", &fmi2_callbacks, false, false);
    CHECK(c);
    CHECK_STATUS(fmi2SetupExperiment(c, false, 0, 0, false, 0), fmi2OK);
    CHECK_STATUS(fmi2EnterInitializationMode(c), fmi2OK);
    CHECK_STATUS(fmi2ExitInitializationMode(c), fmi2OK);
    return c;
}

int main(void) {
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
