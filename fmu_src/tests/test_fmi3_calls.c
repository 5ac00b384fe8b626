/* Bad calls to the FMI 3.0 layer, in C, so that the sanitizer build and valgrind see them: each returns the
 * status FMI 3.0 asks for with one logged error, and the instance is then in the error state (refuses progress,
 * recovers with fmi3Reset).  tests/test_fmi3_calls.py has one test per row of docs/fmi3.md; this is the same
 * ground for the C tools.  Built twice: on the layer with arrays and without (WM3_ARRAYS=0, test_fmi3_calls_scalar),
 * where q is q[1], q[2], q[3] (wallmo_refs3). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "model.h"
#include "variables3.h"

static fmi3Instance cs(void) {
    return fmi3InstantiateCoSimulation("cs", wallmo_token3(), NULL, false, false, false, false, NULL, 0, NULL,
                                       fmi3_logger, NULL);
}
static fmi3Instance me(void) {
    return fmi3InstantiateModelExchange("me", wallmo_token3(), NULL, false, false, NULL, fmi3_logger);
}
static fmi3Instance cs_stepping(void) {
    fmi3Instance c = cs();
    CHECK(c);
    CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0.0, 0.0, true, 1.0), fmi3OK);
    CHECK_STATUS(fmi3ExitInitializationMode(c), fmi3OK);
    return c;
}
static fmi3Instance me_continuous(void) {
    fmi3Instance c = me();
    CHECK(c);
    CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0), fmi3OK);
    CHECK_STATUS(fmi3ExitInitializationMode(c), fmi3OK);
    CHECK_STATUS(fmi3EnterContinuousTimeMode(c), fmi3OK);
    return c;
}

static fmi3Boolean ev, term, early;
static double last;
#define STEP(c, t, h) fmi3DoStep((c), (t), (h), false, &ev, &term, &early, &last)

/* After an error: progress is refused, fmi3Reset makes the instance usable again. */
static void check_error_state_and_reset(fmi3Instance c) {
    CHECK_STATUS(STEP(c, 0.0, 1e-3), fmi3Error);
    CHECK_STATUS(fmi3Terminate(c), fmi3Error);
    fmi3ValueReference q[3];
    const size_t n = wallmo_refs3(VR_Q1, q);
    double v[3];
    CHECK_STATUS(fmi3GetFloat64(c, q, n, v, 3), fmi3OK);
    CHECK_STATUS(fmi3Reset(c), fmi3OK);
    CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0), fmi3OK);
    CHECK_STATUS(fmi3ExitInitializationMode(c), fmi3OK);
    CHECK_STATUS(STEP(c, 0.0, 1e-3), fmi3OK);
    /* back to a fresh instance in Step Mode at t = 0 */
    CHECK_STATUS(fmi3Reset(c), fmi3OK);
    CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0.0, 0.0, true, 1.0), fmi3OK);
    CHECK_STATUS(fmi3ExitInitializationMode(c), fmi3OK);
}

int main(void) {
    const fmi3ValueReference vr_m1 = VR_M1, vr_unknown = 9999, vr_element = VR_Q2, vr_h_int = VR_H_INT,
                             vr_sat = VR_SATURATED1;
    fmi3ValueReference vr_q[3], vr_tau_cmd[3], vr_qdd[3];
    const size_t n3 = wallmo_refs3(VR_Q1, vr_q);
    wallmo_refs3(VR_TAU_CMD1, vr_tau_cmd);
    wallmo_refs3(VR_QDD1, vr_qdd);
    double v3[3] = {0, 0, 0}, v1 = 0.0;

    /* instantiation */
    CHECK(!fmi3InstantiateCoSimulation("x", "{wrong}", NULL, false, false, false, false, NULL, 0, NULL, fmi3_logger,
                                       NULL));
    CHECK(!fmi3InstantiateCoSimulation("x", NULL, NULL, false, false, false, false, NULL, 0, NULL, fmi3_logger, NULL));
    CHECK(!fmi3InstantiateModelExchange("  ", wallmo_token3(), NULL, false, false, NULL, fmi3_logger));
    CHECK(!fmi3InstantiateModelExchange(NULL, wallmo_token3(), NULL, false, false, NULL, NULL));
    CHECK(!fmi3InstantiateCoSimulation("x", wallmo_token3(), NULL, false, false, true, false, NULL, 0, NULL,
                                       fmi3_logger, NULL));
    CHECK(!fmi3InstantiateScheduledExecution("x", wallmo_token3(), NULL, false, false, NULL, fmi3_logger, NULL, NULL,
                                             NULL));
    {
        fmi3Instance c = fmi3InstantiateCoSimulation("x", wallmo_token3(), "relative/no-slash", false, false, false,
                                                     false, NULL, 0, NULL, fmi3_logger, NULL);
        CHECK(c);
        fmi3FreeInstance(c);
    }
    fmi3FreeInstance(NULL);
    CHECK(fmi3DoStep(NULL, 0, 1, false, &ev, &term, &early, &last) == fmi3Error); /* no logger to call */

    /* wrong states */
    {
        fmi3Instance c = cs();
        CHECK_STATUS(STEP(c, 0.0, 1e-3), fmi3Error);
        fmi3FreeInstance(c);
        c = cs();
        CHECK_STATUS(fmi3GetFloat64(c, vr_q, n3, v3, 3), fmi3Error);
        fmi3FreeInstance(c);
        c = cs();
        CHECK_STATUS(fmi3ExitInitializationMode(c), fmi3Error);
        fmi3FreeInstance(c);
        c = cs_stepping();
        CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0, 0, false, 0), fmi3Error);
        check_error_state_and_reset(c);
        fmi3FreeInstance(c);
        c = cs_stepping();
        CHECK_STATUS(fmi3EnterEventMode(c), fmi3Error);
        fmi3FreeInstance(c);
        c = cs_stepping();
        CHECK_STATUS(fmi3EnterStepMode(c), fmi3Error);
        fmi3FreeInstance(c);
        c = cs_stepping();
        CHECK_STATUS(fmi3Terminate(c), fmi3OK);
        CHECK_STATUS(STEP(c, 0.0, 1e-3), fmi3Error);
        fmi3FreeInstance(c);
        c = cs_stepping();
        CHECK_STATUS(fmi3SetTime(c, 0.0), fmi3Error); /* ME function on CS */
        fmi3FreeInstance(c);
        c = me_continuous();
        CHECK_STATUS(STEP(c, 0.0, 1e-3), fmi3Error); /* CS function on ME */
        fmi3FreeInstance(c);
        c = me_continuous();
        fmi3Boolean b[6];
        double t;
        CHECK_STATUS(fmi3UpdateDiscreteStates(c, b, b + 1, b + 2, b + 3, b + 4, &t), fmi3Error);
        fmi3FreeInstance(c);
    }

    /* NULL pointers, unknown value references, wrong sizes */
    {
        fmi3Instance c = cs_stepping();
        CHECK_STATUS(fmi3GetFloat64(c, NULL, 1, v3, 3), fmi3Error);
        check_error_state_and_reset(c);
        CHECK_STATUS(fmi3GetFloat64(c, vr_q, n3, NULL, 3), fmi3Error);
        check_error_state_and_reset(c);
        CHECK_STATUS(fmi3GetFloat64(c, &vr_unknown, 1, v3, 1), fmi3Error);
        check_error_state_and_reset(c);
        /* q[2]: with arrays no variable, without a variable of one value, not three */
        CHECK_STATUS(fmi3GetFloat64(c, &vr_element, 1, v3, WM3_ARRAYS ? 1 : 3), fmi3Error);
        check_error_state_and_reset(c);
        CHECK_STATUS(fmi3GetFloat64(c, vr_q, n3, v3, 2), fmi3Error);
        check_error_state_and_reset(c);
        CHECK_STATUS(fmi3GetBoolean(c, vr_q, n3, (fmi3Boolean *)v3, 3), fmi3Error);
        check_error_state_and_reset(c);
        CHECK_STATUS(fmi3GetFMUState(c, NULL), fmi3Error);
        check_error_state_and_reset(c);
        CHECK_STATUS(STEP(c, 0.0, 1e-3), fmi3OK);
        CHECK_STATUS(fmi3DoStep(c, 1e-3, 1e-3, false, NULL, &term, &early, &last), fmi3Error);
        check_error_state_and_reset(c);
        const fmi3String cats[] = {"logNope"};
        CHECK_STATUS(fmi3SetDebugLogging(c, true, 1, cats), fmi3Error);
        check_error_state_and_reset(c);
        CHECK_STATUS(fmi3SetDebugLogging(c, true, 1, NULL), fmi3Error);
        check_error_state_and_reset(c);
        fmi3FreeInstance(c);
        c = me_continuous();
        double x[6];
        CHECK_STATUS(fmi3GetContinuousStateDerivatives(c, x, 5), fmi3Error);
        fmi3FreeInstance(c);
    }

    /* NaN, Inf, absurd and fixed parameters */
    {
        fmi3Instance c = cs_stepping();
        double bad[3] = {NAN, 0, 0};
        CHECK_STATUS(fmi3SetFloat64(c, vr_tau_cmd, n3, bad, 3), fmi3Error);
        check_error_state_and_reset(c);
        bad[0] = 0.0;
        bad[2] = INFINITY;
        CHECK_STATUS(fmi3SetFloat64(c, vr_tau_cmd, n3, bad, 3), fmi3Error);
        check_error_state_and_reset(c);
        v1 = 20.0;
        CHECK_STATUS(fmi3SetFloat64(c, &vr_m1, 1, &v1, 1), fmi3Error); /* fixed, after initialisation */
        check_error_state_and_reset(c);
        CHECK_STATUS(fmi3SetFloat64(c, vr_q, n3, v3, 3), fmi3Error); /* an output */
        check_error_state_and_reset(c);
        fmi3Boolean t = true;
        CHECK_STATUS(fmi3SetBoolean(c, &vr_sat, 1, &t, 1), fmi3Error);
        check_error_state_and_reset(c);
        fmi3FreeInstance(c);
        c = cs();
        v1 = -1.0;
        CHECK_STATUS(fmi3SetFloat64(c, &vr_m1, 1, &v1, 1), fmi3OK);
        CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0, 0, false, 0), fmi3Error);
        fmi3FreeInstance(c);
        c = cs();
        v1 = 0.0;
        CHECK_STATUS(fmi3SetFloat64(c, &vr_h_int, 1, &v1, 1), fmi3OK);
        CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0, 0, false, 0), fmi3Error);
        fmi3FreeInstance(c);
        c = cs();
        CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0, NAN, false, 0), fmi3Error);
        fmi3FreeInstance(c);
        c = cs();
        CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0, 1.0, true, 0.5), fmi3Error);
        fmi3FreeInstance(c);
    }

    /* doStep: negative, zero, huge, NaN step; backwards communication point; past the stop time */
    {
        fmi3Instance c = cs_stepping();
        const double steps[] = {-1e-3, 0.0, 1e300, NAN, INFINITY};
        for (size_t i = 0; i < sizeof steps / sizeof steps[0]; i++) {
            CHECK_STATUS(STEP(c, 0.0, steps[i]), fmi3Error);
            check_error_state_and_reset(c);
        }
        CHECK_STATUS(STEP(c, 0.0, 1e-3), fmi3OK);
        CHECK_STATUS(STEP(c, 1e-3, 1e-3), fmi3OK);
        CHECK_STATUS(STEP(c, 0.0, 1e-3), fmi3Error); /* backwards: the FMU is at 2e-3 */
        check_error_state_and_reset(c);
        fmi3FreeInstance(c);
        c = cs_stepping();
        CHECK_STATUS(STEP(c, 0.0, 2.0), fmi3Error); /* stop time 1 */
        fmi3FreeInstance(c);
    }

    /* FMU state: garbage, truncated, flipped, wrong interface type, round trip */
    {
        fmi3Instance c = cs_stepping();
        CHECK_STATUS(STEP(c, 0.0, 1e-2), fmi3OK);
        fmi3FMUState s = NULL, t = NULL;
        CHECK_STATUS(fmi3GetFMUState(c, &s), fmi3OK);
        size_t n = 0;
        CHECK_STATUS(fmi3SerializedFMUStateSize(c, s, &n), fmi3OK);
        fmi3Byte *bytes = (fmi3Byte *)malloc(n);
        CHECK_STATUS(fmi3SerializeFMUState(c, s, bytes, n), fmi3OK);
        CHECK_STATUS(fmi3DeserializeFMUState(c, bytes, n - 1, &t), fmi3Error);
        check_error_state_and_reset(c);
        bytes[n / 2] ^= 0x10;
        CHECK_STATUS(fmi3DeserializeFMUState(c, bytes, n, &t), fmi3Error);
        check_error_state_and_reset(c);
        memset(bytes, 0xA5, n);
        CHECK_STATUS(fmi3DeserializeFMUState(c, bytes, n, &t), fmi3Error);
        check_error_state_and_reset(c);
        CHECK_STATUS(fmi3SerializeFMUState(c, s, bytes, n), fmi3OK);
        fmi3Instance m = me_continuous();
        CHECK_STATUS(fmi3DeserializeFMUState(m, bytes, n, &t), fmi3Error);
        fmi3FreeInstance(m);
        CHECK_STATUS(fmi3DeserializeFMUState(c, bytes, n, &t), fmi3OK);
        CHECK_STATUS(fmi3SetFMUState(c, t), fmi3OK);
        double before[3], after[3];
        CHECK_STATUS(fmi3GetFloat64(c, vr_q, n3, before, 3), fmi3OK);
        CHECK_STATUS(STEP(c, 1e-2, 1e-2), fmi3OK);
        CHECK_STATUS(fmi3SetFMUState(c, t), fmi3OK);
        CHECK_STATUS(fmi3GetFloat64(c, vr_q, n3, after, 3), fmi3OK);
        CHECK(memcmp(before, after, sizeof before) == 0);
        CHECK_STATUS(fmi3FreeFMUState(c, &s), fmi3OK);
        CHECK_STATUS(fmi3FreeFMUState(c, &t), fmi3OK);
        CHECK(s == NULL && t == NULL);
        free(bytes);
        fmi3FreeInstance(c);
    }

    /* directional and adjoint derivatives: bad knowns, agreement of the two */
    {
        fmi3Instance c = me_continuous();
        fmi3ValueReference known[6];
        const size_t n_known = wallmo_refs3(VR_Q1, known) + wallmo_refs3(VR_TAU_CMD1, known + n3);
        double seed[6] = {0.1, -0.2, 0.3, 1.0, 2.0, -1.0}, jv[3], w[3] = {1.0, -0.5, 0.25}, wj[6];
        CHECK_STATUS(fmi3GetDirectionalDerivative(c, vr_qdd, n3, &vr_m1, 1, seed, 1, jv, 3), fmi3Error);
        fmi3FreeInstance(c);
        c = me_continuous();
        CHECK_STATUS(fmi3GetDirectionalDerivative(c, vr_qdd, n3, known, n_known, seed, 6, jv, 3), fmi3OK);
        CHECK_STATUS(fmi3GetAdjointDerivative(c, vr_qdd, n3, known, n_known, w, 3, wj, 6), fmi3OK);
        double lhs = 0, rhs = 0;
        for (int i = 0; i < 3; i++) lhs += w[i] * jv[i];
        for (int j = 0; j < 6; j++) rhs += wj[j] * seed[j];
        CHECK(fabs(lhs - rhs) <= 1e-9 * (1.0 + fabs(lhs)));
        fmi3FreeInstance(c);
    }

    /* The event indicators as variables (z, or z[1] .. z[12]) give fmi3GetEventIndicators' values, the last
     * variable alone its last values; a wrong count and a reference past them are refused. */
    {
        fmi3Instance c = me_continuous();
        double z[WM_NZ], zv[WM_NZ];
        fmi3ValueReference zr[WM_NZ];
        const size_t nz = WM3_ARRAYS ? 1 : WM_NZ;
        for (size_t i = 0; i < nz; i++) zr[i] = WM3_VR_EVENT_INDICATORS + (unsigned)i;
        CHECK_STATUS(fmi3GetEventIndicators(c, z, WM_NZ), fmi3OK);
        CHECK_STATUS(fmi3GetFloat64(c, zr, nz, zv, WM_NZ), fmi3OK);
        CHECK(memcmp(z, zv, sizeof z) == 0);
        const fmi3ValueReference last = WM3_VR_EVENT_INDICATORS + (unsigned)nz - 1;
        CHECK_STATUS(fmi3GetFloat64(c, &last, 1, zv, WM_NZ / nz), fmi3OK);
        CHECK(zv[0] == z[WM_NZ - WM_NZ / nz]);
        CHECK_STATUS(fmi3GetFloat64(c, zr, nz, zv, WM_NZ - 1), fmi3Error);
        fmi3FreeInstance(c);
        c = me_continuous();
        const fmi3ValueReference past = WM3_VR_EVENT_INDICATORS + (unsigned)nz;
        CHECK_STATUS(fmi3GetFloat64(c, &past, 1, zv, 1), fmi3Error);
        fmi3FreeInstance(c);
    }

    /* adversarial use: many values in one derivative call, results that overflow, times far from 0, states left
     * to fmi3FreeInstance (the sanitizer build and valgrind see a leak if it does not free them) */
    {
        fmi3Instance c = me_continuous();
        enum { N = 100 };
        const size_t w = WM3_ARRAYS ? 3 : 1; /* values per reference: the vectors' arrays, or their first elements */
        fmi3ValueReference knowns[N], unknowns[N];
        double seeds[3 * N], sens[3 * N], one[3] = {0.01, 0.0, 0.0}, jv[3];
        for (size_t i = 0; i < N; i++) {
            knowns[i] = VR_TAU_CMD1;
            unknowns[i] = VR_QDD1;
            for (size_t j = 0; j < w; j++) seeds[w * i + j] = j == 0 ? 0.01 : 0.0;
        }
        CHECK_STATUS(fmi3GetDirectionalDerivative(c, unknowns, N, knowns, N, seeds, w * N, sens, w * N), fmi3OK);
        CHECK_STATUS(fmi3GetDirectionalDerivative(c, unknowns, 1, knowns, 1, one, w, jv, w), fmi3OK);
        /* the repeated seeds add up, as in FMI 2.0 */
        for (size_t i = 0; i < w * N; i++) CHECK(fabs(sens[i] - N * jv[i % w]) <= 1e-9 * (1.0 + fabs(N * jv[i % w])));
        /* a seed of 1e308 on qd2 overflows qdd1 (the arrays: on the second element of qd) */
        const double huge[3] = {WM3_ARRAYS ? 0.0 : 1e308, WM3_ARRAYS ? 1e308 : 0.0, 0.0};
        const fmi3ValueReference qd = WM3_ARRAYS ? VR_QD1 : VR_QD2, qdd = VR_QDD1;
        CHECK_STATUS(fmi3GetDirectionalDerivative(c, &qdd, 1, &qd, 1, huge, w, jv, w), fmi3Error);
        fmi3FreeInstance(c);
        c = me_continuous();
        const double fast[6] = {0.6, 0.9, 0.97, 1e200, 1e200, 1e200};
        double dx[6];
        CHECK_STATUS(fmi3SetContinuousStates(c, fast, 6), fmi3OK);
        CHECK_STATUS(fmi3GetContinuousStateDerivatives(c, dx, 6), fmi3Error);
        fmi3FreeInstance(c);

        c = cs();
        CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0.0, 1.7e9, false, 0.0), fmi3OK);
        CHECK_STATUS(fmi3ExitInitializationMode(c), fmi3OK);
        CHECK_STATUS(STEP(c, 1.7e9, 1e-3), fmi3OK);
        CHECK_STATUS(STEP(c, 1.7e9 - 1.0, 1e-3), fmi3Error);
        fmi3FreeInstance(c);
        c = cs();
        CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0.0, 1e17, false, 0.0), fmi3OK);
        CHECK_STATUS(fmi3ExitInitializationMode(c), fmi3OK);
        CHECK_STATUS(STEP(c, 1e17, 1.0), fmi3Error);
        fmi3FreeInstance(c);
        c = cs_stepping();
        CHECK_STATUS(STEP(c, 0.0, 1e4), fmi3Error);
        fmi3FMUState kept[10];
        for (int i = 0; i < 10; i++) {
            kept[i] = NULL;
            CHECK_STATUS(fmi3GetFMUState(c, &kept[i]), fmi3OK);
        }
        CHECK_STATUS(fmi3FreeFMUState(c, &kept[3]), fmi3OK);
        fmi3FreeInstance(c);
    }
    return test_report("test_fmi3_calls");
}
