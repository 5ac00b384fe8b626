#include "sim.h"

#include <string.h>

#include "harness.h"

/* tau = g(q) + kp (q_ref - q) - kd qd: gravity compensation from the FMU's own tau_hold output. */
static void control(const double q_ref[3], double kp, double kd, const double q[3], const double qd[3],
                    const double hold[3], double tau[3]) {
    for (int i = 0; i < 3; i++) tau[i] = hold[i] + kp * (q_ref[i] - q[i]) - kd * qd[i];
}

static void sim2(bool cs, const double q_ref[3], double kp, double kd, bool quiet, Trajectory *out) {
    const fmi2CallbackFunctions *cb = quiet ? &fmi2_quiet_callbacks : &fmi2_callbacks;
    fmi2Component c = fmi2Instantiate("loop2", cs ? fmi2CoSimulation : fmi2ModelExchange, wallmo_token(), "", cb,
                                      false, false);
    out->ok = c != NULL;
    if (!c) return;
    const fmi2ValueReference vq[3] = {VR_Q1, VR_Q2, VR_Q3}, vqd[3] = {VR_QD1, VR_QD2, VR_QD3},
                             vh[3] = {VR_TAU_HOLD1, VR_TAU_HOLD2, VR_TAU_HOLD3},
                             vu[3] = {VR_TAU_CMD1, VR_TAU_CMD2, VR_TAU_CMD3};
    bool ok = fmi2SetupExperiment(c, false, 0, 0, false, 0) == fmi2OK && fmi2EnterInitializationMode(c) == fmi2OK &&
              fmi2ExitInitializationMode(c) == fmi2OK;
    if (!cs) {
        fmi2EventInfo info;
        ok = ok && fmi2NewDiscreteStates(c, &info) == fmi2OK && fmi2EnterContinuousTimeMode(c) == fmi2OK;
    }
    double t = 0.0;
    for (int k = 0; ok && k <= SIM_STEPS; k++) {
        double q[3], qd[3], hold[3], tau[3];
        ok = fmi2GetReal(c, vq, 3, q) == fmi2OK && fmi2GetReal(c, vqd, 3, qd) == fmi2OK &&
             fmi2GetReal(c, vh, 3, hold) == fmi2OK;
        control(q_ref, kp, kd, q, qd, hold, tau);
        memcpy(out->q[k], q, sizeof q);
        memcpy(out->tau[k], tau, sizeof tau);
        if (k == SIM_STEPS) break;
        ok = ok && fmi2SetReal(c, vu, 3, tau) == fmi2OK;
        if (cs) {
            ok = ok && fmi2DoStep(c, t, SIM_H, true) == fmi2OK;
        } else {
            /* explicit Euler in ten substeps */
            for (int sub = 1; ok && sub <= 10; sub++) {
                double x[6], dx[6];
                ok = fmi2GetContinuousStates(c, x, 6) == fmi2OK && fmi2GetDerivatives(c, dx, 6) == fmi2OK;
                for (int i = 0; i < 6; i++) x[i] += SIM_H / 10 * dx[i];
                ok = ok && fmi2SetTime(c, t + sub * SIM_H / 10) == fmi2OK && fmi2SetContinuousStates(c, x, 6) == fmi2OK;
            }
        }
        t += SIM_H;
    }
    ok = ok && fmi2Terminate(c) == fmi2OK;
    fmi2FreeInstance(c);
    out->ok = ok;
}

static void sim3(bool cs, const double q_ref[3], double kp, double kd, bool quiet, Trajectory *out) {
    fmi3LogMessageCallback log = quiet ? fmi3_quiet_logger : fmi3_logger;
    fmi3Instance c = cs ? fmi3InstantiateCoSimulation("loop3", wallmo_token3(), NULL, false, false, false, false, NULL,
                                                      0, NULL, log, NULL)
                        : fmi3InstantiateModelExchange("loop3", wallmo_token3(), NULL, false, false, NULL, log);
    out->ok = c != NULL;
    if (!c) return;
    /* FMI 3.0 arrays: one value reference for q, qd, tau_hold, tau_cmd each. */
    fmi3ValueReference vq[3], vqd[3], vh[3], vu[3];
    const size_t n = wallmo_refs3(VR_Q1, vq);
    wallmo_refs3(VR_QD1, vqd);
    wallmo_refs3(VR_TAU_HOLD1, vh);
    wallmo_refs3(VR_TAU_CMD1, vu);
    bool ok = fmi3EnterInitializationMode(c, false, 0, 0, false, 0) == fmi3OK && fmi3ExitInitializationMode(c) == fmi3OK;
    if (!cs) {
        fmi3Boolean b[5];
        double te;
        ok = ok && fmi3UpdateDiscreteStates(c, b, b + 1, b + 2, b + 3, b + 4, &te) == fmi3OK &&
             fmi3EnterContinuousTimeMode(c) == fmi3OK;
    }
    double t = 0.0;
    for (int k = 0; ok && k <= SIM_STEPS; k++) {
        double q[3], qd[3], hold[3], tau[3];
        ok = fmi3GetFloat64(c, vq, n, q, 3) == fmi3OK && fmi3GetFloat64(c, vqd, n, qd, 3) == fmi3OK &&
             fmi3GetFloat64(c, vh, n, hold, 3) == fmi3OK;
        control(q_ref, kp, kd, q, qd, hold, tau);
        memcpy(out->q[k], q, sizeof q);
        memcpy(out->tau[k], tau, sizeof tau);
        if (k == SIM_STEPS) break;
        ok = ok && fmi3SetFloat64(c, vu, n, tau, 3) == fmi3OK;
        if (cs) {
            fmi3Boolean ev, term, early;
            double last;
            ok = ok && fmi3DoStep(c, t, SIM_H, true, &ev, &term, &early, &last) == fmi3OK;
        } else {
            for (int sub = 1; ok && sub <= 10; sub++) {
                double x[6], dx[6];
                ok = fmi3GetContinuousStates(c, x, 6) == fmi3OK && fmi3GetContinuousStateDerivatives(c, dx, 6) == fmi3OK;
                for (int i = 0; i < 6; i++) x[i] += SIM_H / 10 * dx[i];
                ok = ok && fmi3SetTime(c, t + sub * SIM_H / 10) == fmi3OK && fmi3SetContinuousStates(c, x, 6) == fmi3OK;
            }
        }
        t += SIM_H;
    }
    ok = ok && fmi3Terminate(c) == fmi3OK;
    fmi3FreeInstance(c);
    out->ok = ok;
}

void simulate(SimKind kind, const double q_ref[3], double kp, double kd, bool quiet, Trajectory *out) {
    memset(out, 0, sizeof *out);
    switch (kind) {
        case SIM_FMI2_CS: sim2(true, q_ref, kp, kd, quiet, out); break;
        case SIM_FMI3_CS: sim3(true, q_ref, kp, kd, quiet, out); break;
        case SIM_FMI2_ME: sim2(false, q_ref, kp, kd, quiet, out); break;
        case SIM_FMI3_ME: sim3(false, q_ref, kp, kd, quiet, out); break;
    }
}
