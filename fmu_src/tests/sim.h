/* A closed loop in C: a PD controller around the arm, through either FMI layer, in CS or ME (explicit Euler over
 * the ME interface).  Used by the closed-loop test, the thread test and valgrind. */
#ifndef WALLMO_TEST_SIM_H
#define WALLMO_TEST_SIM_H

#include <stdbool.h>

#define SIM_STEPS 400
#define SIM_H 2.5e-3

typedef struct {
    double q[SIM_STEPS + 1][3];
    double tau[SIM_STEPS + 1][3];
    bool ok;
} Trajectory;

typedef enum { SIM_FMI2_CS, SIM_FMI3_CS, SIM_FMI2_ME, SIM_FMI3_ME } SimKind;

/* Run the loop towards target q_ref with gains kp, kd; quiet = no logging (threads). */
void simulate(SimKind kind, const double q_ref[3], double kp, double kd, bool quiet, Trajectory *out);

#endif
