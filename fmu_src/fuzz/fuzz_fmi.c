/* libFuzzer target: the input is a program of FMI calls with their arguments, run against one FMI 2.0 and one
 * FMI 3.0 instance (either may be Co-Simulation or Model Exchange, freed and re-made mid-program).  Any crash,
 * sanitizer report or leak is a bug of the FMU; statuses are free to be anything.  The harness itself passes only
 * valid pointers or NULL, buffers as long as it says, and never step sizes that would take long (the FMU allows
 * up to 1e8 substeps of h_int in one step; here h_int is never set and steps are at most 0.05 s unless absurd). */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "variables.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

typedef struct {
    const uint8_t *p;
    size_t n;
} Reader;

static unsigned byte(Reader *r) {
    if (!r->n) return 0;
    r->n--;
    return *r->p++;
}

static const double special[] = {0.0,  -0.0,   1.0,     -1.0,  1e-3,   1e-2,      0.05,     -1e-3,     NAN,
                                 INFINITY, -INFINITY, 1e300, -1e300, 5e-324, 2.2250738585072014e-308, 1e9, 0.6,
                                 0.9,  130.0,  -130.0,  1e6,   -1e-12, 3.14159,   1e-4};
#define N_SPECIAL (sizeof special / sizeof special[0])

/* A double: one of the specials, or 8 raw bytes. */
static double number(Reader *r) {
    const unsigned k = byte(r);
    if (k < 200) return special[k % N_SPECIAL];
    double d = 0.0;
    uint8_t b[8] = {0};
    for (int i = 0; i < 8; i++) b[i] = (uint8_t)byte(r);
    memcpy(&d, b, sizeof d);
    return d;
}

/* A step size that runs quickly: absurd ones are refused by the FMU before any work. */
static double step_size(Reader *r) {
    const double h = number(r);
    if (isfinite(h) && h > 0.05 && h < 1e12) return 0.05;
    return h;
}

static unsigned value_reference(Reader *r) {
    const unsigned k = byte(r);
    unsigned vr = k < 240 ? k % (WM_N_VARIABLES + 4) : 0xffffffffu - (k - 240);
    if (vr == VR_H_INT) vr = VR_TAU_CMD1; /* never make steps slow */
    return vr;
}

static void logger2(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e, (void)n, (void)s, (void)c, (void)m;
}
static void logger3(fmi3InstanceEnvironment e, fmi3Status s, fmi3String c, fmi3String m) {
    (void)e, (void)s, (void)c;
    volatile size_t n = m ? strlen(m) : 0; /* the message must be a valid string */
    (void)n;
}
static const fmi2CallbackFunctions callbacks2 = {logger2, calloc, free, NULL, NULL};

#define BUF 64

static void run(Reader *r) {
    char token[WM_GUID_SIZE];
    wm_guid(token);
    fmi2Component c2 = NULL;
    fmi3Instance c3 = NULL;
    fmi2FMUstate s2[2] = {NULL, NULL};
    fmi3FMUState s3[2] = {NULL, NULL};
    double t2 = 0.0, t3 = 0.0;
    unsigned vrs[BUF];
    double vals[BUF], out[BUF];
    uint8_t bytes[4096];
    int steps = 0;
    while (r->n && steps < 400) {
        steps++;
        const unsigned op = byte(r);
        const unsigned nvr = byte(r) % 8;
        for (unsigned i = 0; i < nvr; i++) vrs[i] = value_reference(r);
        const unsigned nval = byte(r) % (BUF / 2);
        for (unsigned i = 0; i < nval; i++) vals[i] = number(r);
        const int use_null = (op & 0x80) && byte(r) < 16;
        const unsigned which = byte(r) & 1;
        switch (op % 40) {
            /* ------------------------------------------------------------ FMI 2.0 */
            case 0:
                if (c2) break;
                c2 = fmi2Instantiate(which ? "fz2" : " ", (op >> 6) & 1 ? fmi2ModelExchange : fmi2CoSimulation,
                                     byte(r) < 8 ? "{bad}" : token, "", &callbacks2, false, byte(r) & 1);
                if (!c2) c2 = fmi2Instantiate("fz2", fmi2CoSimulation, token, "", &callbacks2, false, false);
                t2 = 0.0;
                break;
            case 1:
                for (int i = 0; i < 2; i++) fmi2FreeFMUstate(c2, &s2[i]);
                fmi2FreeInstance(c2);
                c2 = NULL;
                break;
            case 2: fmi2SetupExperiment(c2, which, number(r), t2 = number(r), byte(r) & 1, number(r)); break;
            case 3: fmi2EnterInitializationMode(c2); break;
            case 4: fmi2ExitInitializationMode(c2); break;
            case 5: fmi2Terminate(c2); break;
            case 6: fmi2Reset(c2); t2 = 0.0; break;
            case 7: fmi2SetReal(c2, use_null ? NULL : vrs, nvr, vals); break;
            case 8: fmi2GetReal(c2, vrs, nvr, use_null ? NULL : out); break;
            case 9: {
                fmi2Boolean b[8] = {0};
                if (which) fmi2GetBoolean(c2, vrs, nvr, b); else fmi2SetBoolean(c2, vrs, nvr, b);
                break;
            }
            case 10: {
                const double h = step_size(r);
                const double t = byte(r) < 200 ? t2 : number(r);
                if (fmi2DoStep(c2, t, h, false) == fmi2OK) t2 = t + h;
                break;
            }
            case 11: fmi2GetFMUstate(c2, use_null ? NULL : &s2[which]); break;
            case 12: if (s2[which]) fmi2SetFMUstate(c2, s2[which]); break;
            case 13: {
                size_t n = 0;
                if (s2[which] && fmi2SerializedFMUstateSize(c2, s2[which], &n) == fmi2OK && n <= sizeof bytes &&
                    fmi2SerializeFMUstate(c2, s2[which], (fmi2Byte *)bytes, n) == fmi2OK) {
                    const size_t flip = byte(r);
                    if (flip < n && (op & 0x40)) bytes[flip] ^= (uint8_t)byte(r);
                    fmi2DeSerializeFMUstate(c2, (const fmi2Byte *)bytes, byte(r) < 8 ? n - 1 : n, &s2[!which]);
                }
                break;
            }
            case 14: {
                const size_t n = r->n < 600 ? r->n : 600;
                fmi2DeSerializeFMUstate(c2, (const fmi2Byte *)r->p, n, &s2[which]);
                r->p += n / 2;
                r->n -= n / 2;
                break;
            }
            case 15: {
                const unsigned nk = nval % 8;
                fmi2GetDirectionalDerivative(c2, vrs, nvr, vrs + (nvr > 3 ? 3 : 0), nk < nvr ? nk : nvr, vals, out);
                break;
            }
            case 16: {
                double x[6];
                memcpy(x, vals, sizeof x);
                fmi2SetContinuousStates(c2, x, byte(r) < 8 ? 5 : 6);
                break;
            }
            case 17: {
                double x[12];
                fmi2GetDerivatives(c2, x, 6);
                fmi2GetEventIndicators(c2, x, 12);
                fmi2GetContinuousStates(c2, x, which ? 6 : 7 - 1);
                break;
            }
            case 18: {
                fmi2EventInfo info;
                fmi2Boolean a, b;
                fmi2EnterEventMode(c2);
                fmi2NewDiscreteStates(c2, use_null ? NULL : &info);
                fmi2EnterContinuousTimeMode(c2);
                fmi2CompletedIntegratorStep(c2, false, &a, &b);
                fmi2SetTime(c2, number(r));
                break;
            }
            case 19: {
                const char *cats[2] = {"logEvents", which ? "nope" : "logCalls"};
                fmi2SetDebugLogging(c2, byte(r) & 1, byte(r) % 3, use_null ? NULL : cats);
                fmi2Status st;
                fmi2Real rs;
                fmi2GetStatus(c2, fmi2DoStepStatus, &st);
                fmi2GetRealStatus(c2, fmi2LastSuccessfulTime, &rs);
                break;
            }
            /* ------------------------------------------------------------ FMI 3.0 */
            case 20:
                if (c3) break;
                if ((op >> 6) & 1)
                    c3 = fmi3InstantiateModelExchange(which ? "fz3" : "", byte(r) < 8 ? "{bad}" : token,
                                                      byte(r) < 128 ? NULL : "rel", false, byte(r) & 1, NULL, logger3);
                else
                    c3 = fmi3InstantiateCoSimulation("fz3", byte(r) < 8 ? "{bad}" : token, NULL, false, byte(r) & 1,
                                                     byte(r) < 8, false, NULL, 0, NULL, logger3, NULL);
                if (!c3)
                    c3 = fmi3InstantiateCoSimulation("fz3", token, NULL, false, false, false, false, NULL, 0, NULL,
                                                     logger3, NULL);
                t3 = 0.0;
                break;
            case 21:
                for (int i = 0; i < 2; i++) fmi3FreeFMUState(c3, &s3[i]);
                fmi3FreeInstance(c3);
                c3 = NULL;
                break;
            case 22:
                t3 = number(r);
                fmi3EnterInitializationMode(c3, which, number(r), t3, byte(r) & 1, number(r));
                break;
            case 23: fmi3ExitInitializationMode(c3); break;
            case 24: fmi3Terminate(c3); break;
            case 25: fmi3Reset(c3); t3 = 0.0; break;
            case 26: fmi3SetFloat64(c3, use_null ? NULL : vrs, nvr, vals, nval); break;
            case 27: fmi3GetFloat64(c3, vrs, nvr, use_null ? NULL : out, nval); break;
            case 28: {
                fmi3Boolean b[BUF] = {0};
                if (which) fmi3GetBoolean(c3, vrs, nvr, b, nval); else fmi3SetBoolean(c3, vrs, nvr, b, nval);
                break;
            }
            case 29: {
                const double h = step_size(r);
                const double t = byte(r) < 200 ? t3 : number(r);
                fmi3Boolean ev, term, early;
                double last;
                if (fmi3DoStep(c3, t, h, false, &ev, use_null ? NULL : &term, &early, &last) == fmi3OK) t3 = last;
                break;
            }
            case 30: fmi3GetFMUState(c3, use_null ? NULL : &s3[which]); break;
            case 31: if (s3[which]) fmi3SetFMUState(c3, s3[which]); break;
            case 32: {
                size_t n = 0;
                if (s3[which] && fmi3SerializedFMUStateSize(c3, s3[which], &n) == fmi3OK && n <= sizeof bytes &&
                    fmi3SerializeFMUState(c3, s3[which], bytes, n) == fmi3OK) {
                    const size_t flip = byte(r);
                    if (flip < n && (op & 0x40)) bytes[flip] ^= (uint8_t)byte(r);
                    fmi3DeserializeFMUState(c3, bytes, byte(r) < 8 ? n - 1 : n, &s3[!which]);
                }
                break;
            }
            case 33: {
                const size_t n = r->n < 800 ? r->n : 800;
                fmi3DeserializeFMUState(c3, r->p, n, &s3[which]);
                r->p += n / 2;
                r->n -= n / 2;
                break;
            }
            case 34: {
                const unsigned split = nvr / 2, nseed = byte(r) % BUF, nsens = byte(r) % BUF;
                if (which)
                    fmi3GetDirectionalDerivative(c3, vrs, split, vrs + split, nvr - split, vals, nseed, out, nsens);
                else
                    fmi3GetAdjointDerivative(c3, vrs, split, vrs + split, nvr - split, vals, nseed, out, nsens);
                break;
            }
            case 35: {
                double x[6];
                memcpy(x, vals, sizeof x);
                fmi3SetContinuousStates(c3, x, byte(r) < 8 ? 5 : 6);
                break;
            }
            case 36: {
                double x[12];
                size_t n;
                fmi3GetContinuousStateDerivatives(c3, x, 6);
                fmi3GetEventIndicators(c3, x, which ? 12 : 11);
                fmi3GetContinuousStates(c3, x, 6);
                fmi3GetNominalsOfContinuousStates(c3, x, 6);
                fmi3GetNumberOfContinuousStates(c3, use_null ? NULL : &n);
                break;
            }
            case 37: {
                fmi3Boolean a, b, cc, d, e;
                double te;
                fmi3EnterEventMode(c3);
                fmi3UpdateDiscreteStates(c3, &a, &b, &cc, &d, use_null ? NULL : &e, &te);
                fmi3EnterContinuousTimeMode(c3);
                fmi3CompletedIntegratorStep(c3, false, &a, &b);
                fmi3SetTime(c3, number(r));
                break;
            }
            case 38: {
                const char *cats[2] = {"logEvents", which ? "nope" : "logStatusError"};
                fmi3SetDebugLogging(c3, byte(r) & 1, byte(r) % 3, use_null ? NULL : cats);
                fmi3EnterStepMode(c3);
                fmi3GetOutputDerivatives(c3, vrs, nvr, NULL, out, nval);
                break;
            }
            case 39: {
                int32_t i32[BUF];
                const char *strs[BUF];
                fmi3GetInt32(c3, vrs, nvr, i32, nval);
                fmi3GetString(c3, vrs, nvr, strs, nval);
                fmi3GetClock(c3, vrs, nvr, NULL);
                fmi3EvaluateDiscreteStates(c3);
                fmi3EnterConfigurationMode(c3);
                break;
            }
        }
    }
    for (int i = 0; i < 2; i++) {
        fmi2FreeFMUstate(c2, &s2[i]);
        fmi3FreeFMUState(c3, &s3[i]);
    }
    /* A state made by one instance outlives it only in the fuzz harness's own bookkeeping: free with NULL. */
    for (int i = 0; i < 2; i++) {
        free(s2[i]);
        free(s3[i]);
    }
    fmi2FreeInstance(c2);
    fmi3FreeInstance(c3);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    Reader r = {data, size};
    run(&r);
    return 0;
}
