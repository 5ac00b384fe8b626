/* A PD loop around the arm through both FMI layers, CS and ME: the two layers give the same numbers bit for bit,
 * the loop settles near its target, and (under valgrind) nothing leaks after fmi2/fmi3FreeInstance. */
#include <math.h>
#include <string.h>

#include "harness.h"
#include "sim.h"

static Trajectory a, b;

int main(void) {
    const double q_ref[3] = {0.7, 0.95, 0.9};
    for (int me = 0; me < 2; me++) {
        simulate(me ? SIM_FMI2_ME : SIM_FMI2_CS, q_ref, 4000.0, 600.0, false, &a);
        simulate(me ? SIM_FMI3_ME : SIM_FMI3_CS, q_ref, 4000.0, 600.0, false, &b);
        CHECK(a.ok && b.ok);
        CHECK(memcmp(a.q, b.q, sizeof a.q) == 0);
        CHECK(memcmp(a.tau, b.tau, sizeof a.tau) == 0);
        for (int i = 0; i < 3; i++) CHECK(isfinite(a.q[SIM_STEPS][i]));
    }
    /* The CS loop settles: 1 s of a stiff PD with gravity compensation. */
    simulate(SIM_FMI3_CS, q_ref, 4000.0, 600.0, false, &b);
    for (int i = 0; i < 3; i++) CHECK(fabs(b.q[SIM_STEPS][i] - q_ref[i]) < 0.05);
    return test_report("test_closed_loop");
}
