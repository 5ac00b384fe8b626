/* The one table of the FMU's variables: name, value reference (the row's position), causality, variability,
 * initial, start value, range, unit, where the value lives in WmModel, what it depends on (for ModelStructure)
 * and a description.  The FMI layer, the model-description generator and the instantiation token all read it;
 * the Python harness reads the generated modelDescription.xml.  Adding a row here is all it takes to add a
 * variable.
 *
 * X(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, MIN, MAX, INTERVAL, UNIT, FIELD, DEPS, DESCRIPTION)
 *   ID        enum tag of the value reference
 *   START     a C literal, copied verbatim into the XML (so both sides read the same digits); ignored where
 *             INITIAL is calculated
 *   MIN, MAX  the range of physically meaningful values, C literals copied verbatim into the XML's min and max
 *             and into wm_check_parameters' message; -INFINITY / INFINITY: no bound, no attribute
 *   INTERVAL  closed [MIN, MAX], open_min (MIN, MAX] or open_max [MIN, MAX): FMI's min and max are inclusive,
 *             so the XML carries the closed interval and wm_check_parameters refuses the excluded end too
 *   DEPS      space-separated names of the states and inputs the variable depends on; "" for none
 *
 * Every parameter has a range, and wm_check_parameters refuses a value outside it at initialisation.  The ranges
 * are wide enough for any arm of this build, not Table 3's working values, and hold every start value and every
 * value the shipped scenarios, sweeps and tests set:
 *   lengths          [0, 10] m; delta_x [-10, 10] m, as it is a signed offset along x3 (the panel may sit on
 *                    either side of link 3; tests/test_dynamics.py moves it to -0.1 m); lc1_offset .. lc3_offset
 *                    [-10, 10] m, as a real centre of mass may lie either side of Table 4's
 *   masses           (0, 1000] kg: every link is a body (the FMU always refused a zero mass); m_payload
 *                    [0, 130] kg, the rated load (none to the heaviest panel)
 *   g                [0, 20] m/s2
 *   kf, k_stop, d_stop   [0, 1e4], [0, 1e9], [0, 1e7] in their units: dissipation and stiffness, never negative
 *   q_min, q_max, q_start   [-pi, pi] rad for the revolute joints 1 and 3, [0, 5] m for the prismatic joint 2
 *   qd_start         [-10, 10] rad/s and [-5, 5] m/s
 *   tau_min, tau_max [-1e5, 0) and (0, 1e5] N.m or N: a bound of 0 would be a joint with no actuator that way
 *   h_int            [1e-7, 0.1] s: 1e-7 s is already 1e7 substeps per simulated second, and 0.1 s is coarser
 *                    than any motion of the arm (a step that large only makes sense with the end stops softened)
 * Inputs are not limited (the FMU clamps tau_cmd to the actuator bounds: physics, not an invalid input), nor are
 * outputs, calculated parameters or time. */
#ifndef WALLMO_VARIABLES_H
#define WALLMO_VARIABLES_H

#include <math.h>

#define WM_INDEPENDENT "time"

/* Reals: the independent variable, parameters, calculated parameters, inputs, states, outputs, locals. */
#define WM_REALS(X) \
    X(VR_TIME, "time", independent, continuous, none, 0.0, -INFINITY, INFINITY, closed, "s", time, "", "Simulation time") \
    X(VR_A2, "a2", parameter, fixed, exact, 0.152, 0.0, 10.0, closed, "m", p.a2, "", "Offset a2 of Table 1 (Table 2)") \
    X(VR_DELTA_X, "delta_x", parameter, fixed, exact, 0.2262, -10.0, 10.0, closed, "m", p.delta_x, "", "Tool offset along x3, displacement of the panel (Table 2)") \
    X(VR_DELTA_Y, "delta_y", parameter, fixed, exact, 1.0, 0.0, 10.0, closed, "m", p.delta_y, "", "Tool offset along y3, elevation of the panel (Table 2)") \
    X(VR_M1, "m1", parameter, fixed, exact, 9.0, 0.0, 1000.0, open_min, "kg", p.m1, "", "Mass of link 1 (Table 4)") \
    X(VR_M2, "m2", parameter, fixed, exact, 9.0, 0.0, 1000.0, open_min, "kg", p.m2, "", "Mass of link 2 (Table 4)") \
    X(VR_M3, "m3", parameter, fixed, exact, 10.0, 0.0, 1000.0, open_min, "kg", p.m3, "", "Mass of link 3 without the glass (Table 4 gives 90 kg with glass)") \
    X(VR_M_PAYLOAD, "m_payload", parameter, fixed, exact, 80.0, 0.0, 130.0, closed, "kg", p.m_payload, "", "Mass of the glass panel carried by link 3, 0 to 130 kg") \
    X(VR_R1, "r1", parameter, fixed, exact, 0.217, 0.0, 10.0, closed, "m", p.r1, "", "Radius of link 1 (Table 4)") \
    X(VR_R2, "r2", parameter, fixed, exact, 0.192, 0.0, 10.0, closed, "m", p.r2, "", "Radius of link 2 (Table 4)") \
    X(VR_H1, "h1", parameter, fixed, exact, 0.627, 0.0, 10.0, closed, "m", p.h1, "", "Height of link 1 (Table 4)") \
    X(VR_H2, "h2", parameter, fixed, exact, 0.5, 0.0, 10.0, closed, "m", p.h2, "", "Height of link 2 (Table 4)") \
    X(VR_W3, "w3", parameter, fixed, exact, 0.5, 0.0, 10.0, closed, "m", p.w3, "", "Width of link 3 (Table 4)") \
    X(VR_D3, "d3", parameter, fixed, exact, 0.15, 0.0, 10.0, closed, "m", p.d3, "", "Depth of link 3 (Table 4)") \
    X(VR_H3, "h3", parameter, fixed, exact, 1.0, 0.0, 10.0, closed, "m", p.h3, "", "Height of link 3 (Table 4)") \
    X(VR_LC1_OFFSET, "lc1_offset", parameter, fixed, exact, 0.0, -10.0, 10.0, closed, "m", p.lc1_offset, "", "Offset of link 1's centre of mass along y1 from Table 4's h1/2") \
    X(VR_LC2_OFFSET, "lc2_offset", parameter, fixed, exact, 0.0, -10.0, 10.0, closed, "m", p.lc2_offset, "", "Offset of link 2's centre of mass along z2 from Table 4's h2/2") \
    X(VR_LC3_OFFSET, "lc3_offset", parameter, fixed, exact, 0.0, -10.0, 10.0, closed, "m", p.lc3_offset, "", "Offset of link 3's centre of mass along y3 from Table 4's 2 h3/3") \
    X(VR_KF1, "kf[1]", parameter, fixed, exact, 2.0, 0.0, 1.0e4, closed, "N.m.s/rad", p.kf[0], "", "Viscous friction of joint 1 (Table 4)") \
    X(VR_KF2, "kf[2]", parameter, fixed, exact, 2.0, 0.0, 1.0e4, closed, "N.s/m", p.kf[1], "", "Viscous friction of joint 2 (Table 4)") \
    X(VR_KF3, "kf[3]", parameter, fixed, exact, 0.6, 0.0, 1.0e4, closed, "N.m.s/rad", p.kf[2], "", "Viscous friction of joint 3 (Table 4)") \
    X(VR_G, "g", parameter, fixed, exact, 9.81, 0.0, 20.0, closed, "m/s2", p.g, "", "Gravity, acting along -y of the base frame") \
    X(VR_Q_MIN1, "q_min[1]", parameter, fixed, exact, -0.1016, -3.141592653589793, 3.141592653589793, closed, "rad", p.q_min[0], "", "Lower limit of joint 1 (Table 3)") \
    X(VR_Q_MIN2, "q_min[2]", parameter, fixed, exact, 0.702, 0.0, 5.0, closed, "m", p.q_min[1], "", "Lower limit of joint 2 (Table 3)") \
    X(VR_Q_MIN3, "q_min[3]", parameter, fixed, exact, 0.0, -3.141592653589793, 3.141592653589793, closed, "rad", p.q_min[2], "", "Lower limit of joint 3 (Table 3)") \
    X(VR_Q_MAX1, "q_max[1]", parameter, fixed, exact, 1.3216, -3.141592653589793, 3.141592653589793, closed, "rad", p.q_max[0], "", "Upper limit of joint 1 (Table 3)") \
    X(VR_Q_MAX2, "q_max[2]", parameter, fixed, exact, 1.202, 0.0, 5.0, closed, "m", p.q_max[1], "", "Upper limit of joint 2 (Table 3)") \
    X(VR_Q_MAX3, "q_max[3]", parameter, fixed, exact, 1.5707963267948966, -3.141592653589793, 3.141592653589793, closed, "rad", p.q_max[2], "", "Upper limit of joint 3 (Table 3)") \
    X(VR_TAU_MIN1, "tau_min[1]", parameter, fixed, exact, -1000.0, -1.0e5, 0.0, open_max, "N.m", p.tau_min[0], "", "Lower actuator bound of joint 1 (Table 3)") \
    X(VR_TAU_MIN2, "tau_min[2]", parameter, fixed, exact, -3600.0, -1.0e5, 0.0, open_max, "N", p.tau_min[1], "", "Lower actuator bound of joint 2 (Table 3)") \
    X(VR_TAU_MIN3, "tau_min[3]", parameter, fixed, exact, -412.0, -1.0e5, 0.0, open_max, "N.m", p.tau_min[2], "", "Lower actuator bound of joint 3 (Table 3)") \
    X(VR_TAU_MAX1, "tau_max[1]", parameter, fixed, exact, 1000.0, 0.0, 1.0e5, open_min, "N.m", p.tau_max[0], "", "Upper actuator bound of joint 1 (Table 3)") \
    X(VR_TAU_MAX2, "tau_max[2]", parameter, fixed, exact, 3600.0, 0.0, 1.0e5, open_min, "N", p.tau_max[1], "", "Upper actuator bound of joint 2 (Table 3)") \
    X(VR_TAU_MAX3, "tau_max[3]", parameter, fixed, exact, 412.0, 0.0, 1.0e5, open_min, "N.m", p.tau_max[2], "", "Upper actuator bound of joint 3 (Table 3)") \
    X(VR_K_STOP1, "k_stop[1]", parameter, fixed, exact, 1.0e6, 0.0, 1.0e9, closed, "N.m/rad", p.k_stop[0], "", "End-stop stiffness of joint 1") \
    X(VR_K_STOP2, "k_stop[2]", parameter, fixed, exact, 1.0e6, 0.0, 1.0e9, closed, "N/m", p.k_stop[1], "", "End-stop stiffness of joint 2") \
    X(VR_K_STOP3, "k_stop[3]", parameter, fixed, exact, 1.0e6, 0.0, 1.0e9, closed, "N.m/rad", p.k_stop[2], "", "End-stop stiffness of joint 3") \
    X(VR_D_STOP1, "d_stop[1]", parameter, fixed, exact, 2.0e4, 0.0, 1.0e7, closed, "N.m.s/rad", p.d_stop[0], "", "End-stop damping of joint 1") \
    X(VR_D_STOP2, "d_stop[2]", parameter, fixed, exact, 2.0e4, 0.0, 1.0e7, closed, "N.s/m", p.d_stop[1], "", "End-stop damping of joint 2") \
    X(VR_D_STOP3, "d_stop[3]", parameter, fixed, exact, 2.0e4, 0.0, 1.0e7, closed, "N.m.s/rad", p.d_stop[2], "", "End-stop damping of joint 3") \
    X(VR_H_INT, "h_int", parameter, fixed, exact, 1.0e-4, 1.0e-7, 0.1, closed, "s", p.h_int, "", "Largest step of the internal fixed-step integrator (classical Runge-Kutta, Co-Simulation)") \
    X(VR_Q_START1, "q_start[1]", parameter, fixed, exact, 0.6, -3.141592653589793, 3.141592653589793, closed, "rad", p.q_start[0], "", "Initial position of joint 1") \
    X(VR_Q_START2, "q_start[2]", parameter, fixed, exact, 0.9, 0.0, 5.0, closed, "m", p.q_start[1], "", "Initial position of joint 2") \
    X(VR_Q_START3, "q_start[3]", parameter, fixed, exact, 0.9707963267948966, -3.141592653589793, 3.141592653589793, closed, "rad", p.q_start[2], "", "Initial position of joint 3 (panel vertical)") \
    X(VR_QD_START1, "qd_start[1]", parameter, fixed, exact, 0.0, -10.0, 10.0, closed, "rad/s", p.qd_start[0], "", "Initial velocity of joint 1") \
    X(VR_QD_START2, "qd_start[2]", parameter, fixed, exact, 0.0, -5.0, 5.0, closed, "m/s", p.qd_start[1], "", "Initial velocity of joint 2") \
    X(VR_QD_START3, "qd_start[3]", parameter, fixed, exact, 0.0, -10.0, 10.0, closed, "rad/s", p.qd_start[2], "", "Initial velocity of joint 3") \
    X(VR_LC1, "lc1", calculatedParameter, fixed, calculated, 0.0, -INFINITY, INFINITY, closed, "m", c.lc1, "", "Centre of mass of link 1 along y1: h1/2 + lc1_offset (Table 4: h1/2)") \
    X(VR_LC2, "lc2", calculatedParameter, fixed, calculated, 0.0, -INFINITY, INFINITY, closed, "m", c.lc2, "", "Centre of mass of link 2 along z2 from frame 2: h2/2 + lc2_offset (Table 4: h2/2)") \
    X(VR_LC3, "lc3", calculatedParameter, fixed, calculated, 0.0, -INFINITY, INFINITY, closed, "m", c.lc3, "", "Centre of mass of link 3 along y3: 2 h3/3 + lc3_offset (Table 4: 2 h3/3)") \
    X(VR_I1_33, "I1_33", calculatedParameter, fixed, calculated, 0.0, -INFINITY, INFINITY, closed, "kg.m2", c.I1_33, "", "Inertia of link 1 about its centre of mass, axis z0: m1 r1^2/12 (Table 4)") \
    X(VR_I2_22, "I2_22", calculatedParameter, fixed, calculated, 0.0, -INFINITY, INFINITY, closed, "kg.m2", c.I2_22, "", "Inertia of link 2 about its centre of mass, axis z0: m2 (3 r2^2 + h2^2)/12 (Table 4)") \
    X(VR_I3_33, "I3_33", calculatedParameter, fixed, calculated, 0.0, -INFINITY, INFINITY, closed, "kg.m2", c.I3_33, "", "Inertia of link 3 with glass about its centre of mass, axis z0: (m3 + m_payload)(w3^2 + h3^2)/12 (Table 4)") \
    X(VR_TAU_CMD1, "tau_cmd[1]", input, continuous, none, 0.0, -INFINITY, INFINITY, closed, "N.m", tau_cmd[0], "", "Commanded torque of joint 1") \
    X(VR_TAU_CMD2, "tau_cmd[2]", input, continuous, none, 0.0, -INFINITY, INFINITY, closed, "N", tau_cmd[1], "", "Commanded force of joint 2") \
    X(VR_TAU_CMD3, "tau_cmd[3]", input, continuous, none, 0.0, -INFINITY, INFINITY, closed, "N.m", tau_cmd[2], "", "Commanded torque of joint 3") \
    X(VR_Q1, "q[1]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "rad", x[0], "q[1]", "Position of joint 1") \
    X(VR_Q2, "q[2]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "m", x[1], "q[2]", "Position of joint 2") \
    X(VR_Q3, "q[3]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "rad", x[2], "q[3]", "Position of joint 3") \
    X(VR_QD1, "qd[1]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "rad/s", x[3], "qd[1]", "Velocity of joint 1") \
    X(VR_QD2, "qd[2]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "m/s", x[4], "qd[2]", "Velocity of joint 2") \
    X(VR_QD3, "qd[3]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "rad/s", x[5], "qd[3]", "Velocity of joint 3") \
    X(VR_TAU1, "tau[1]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "N.m", out.tau[0], "tau_cmd[1]", "Applied torque of joint 1 (the command clamped to Table 3)") \
    X(VR_TAU2, "tau[2]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "N", out.tau[1], "tau_cmd[2]", "Applied force of joint 2 (the command clamped to Table 3)") \
    X(VR_TAU3, "tau[3]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "N.m", out.tau[2], "tau_cmd[3]", "Applied torque of joint 3 (the command clamped to Table 3)") \
    X(VR_TAU_HOLD1, "tau_hold[1]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "N.m", out.tau_hold[0], "q[1] q[2] q[3]", "Holding torque of joint 1, g1(q)") \
    X(VR_TAU_HOLD2, "tau_hold[2]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "N", out.tau_hold[1], "q[1] q[2] q[3]", "Holding force of joint 2, g2(q)") \
    X(VR_TAU_HOLD3, "tau_hold[3]", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "N.m", out.tau_hold[2], "q[1] q[2] q[3]", "Holding torque of joint 3, g3(q)") \
    X(VR_X, "x", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "m", out.pose[0], "q[1] q[2] q[3]", "Tool position x in the base frame, eq. (3)") \
    X(VR_Y, "y", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "m", out.pose[1], "q[1] q[2] q[3]", "Tool position y (height) in the base frame, eq. (3)") \
    X(VR_THETA, "theta", output, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "rad", out.pose[2], "q[1] q[2] q[3]", "Tool orientation q1 + q3 - pi/2, eq. (3)") \
    X(VR_QDD1, "qdd[1]", local, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "rad/s2", out.qdd[0], "q[1] q[2] q[3] qd[1] qd[2] qd[3] tau_cmd[1] tau_cmd[2] tau_cmd[3]", "Acceleration of joint 1") \
    X(VR_QDD2, "qdd[2]", local, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "m/s2", out.qdd[1], "q[1] q[2] q[3] qd[1] qd[2] qd[3] tau_cmd[1] tau_cmd[2] tau_cmd[3]", "Acceleration of joint 2") \
    X(VR_QDD3, "qdd[3]", local, continuous, calculated, 0.0, -INFINITY, INFINITY, closed, "rad/s2", out.qdd[2], "q[1] q[2] q[3] qd[1] qd[2] qd[3] tau_cmd[1] tau_cmd[2] tau_cmd[3]", "Acceleration of joint 3")

/* Booleans: discrete outputs that follow the Reals. */
#define WM_BOOLEANS(X) \
    X(VR_SATURATED1, "saturated[1]", output, discrete, calculated, false, -INFINITY, INFINITY, closed, "", out.saturated[0], "tau_cmd[1]", "Joint 1's command is at or beyond its actuator bound") \
    X(VR_SATURATED2, "saturated[2]", output, discrete, calculated, false, -INFINITY, INFINITY, closed, "", out.saturated[1], "tau_cmd[2]", "Joint 2's command is at or beyond its actuator bound") \
    X(VR_SATURATED3, "saturated[3]", output, discrete, calculated, false, -INFINITY, INFINITY, closed, "", out.saturated[2], "tau_cmd[3]", "Joint 3's command is at or beyond its actuator bound") \
    X(VR_AT_LIMIT1, "at_limit[1]", output, discrete, calculated, false, -INFINITY, INFINITY, closed, "", out.at_limit[0], "q[1]", "Joint 1 is past a joint limit, in its end stop") \
    X(VR_AT_LIMIT2, "at_limit[2]", output, discrete, calculated, false, -INFINITY, INFINITY, closed, "", out.at_limit[1], "q[2]", "Joint 2 is past a joint limit, in its end stop") \
    X(VR_AT_LIMIT3, "at_limit[3]", output, discrete, calculated, false, -INFINITY, INFINITY, closed, "", out.at_limit[2], "q[3]", "Joint 3 is past a joint limit, in its end stop")

/* The continuous states in order, with their derivatives (ModelExchange). */
#define WM_STATES(X) \
    X("q[1]", "qd[1]") X("q[2]", "qd[2]") X("q[3]", "qd[3]") \
    X("qd[1]", "qdd[1]") X("qd[2]", "qdd[2]") X("qd[3]", "qdd[3]")

/* The INTERVAL column. */
enum WmInterval { WM_INTERVAL_closed, WM_INTERVAL_open_min, WM_INTERVAL_open_max };

#define WM_TAG(ID, ...) ID,
enum WmValueReference { WM_REALS(WM_TAG) WM_BOOLEANS(WM_TAG) WM_N_VARIABLES };
#undef WM_TAG

#define WM_COUNT(...) +1
enum { WM_N_REALS = 0 WM_REALS(WM_COUNT), WM_N_BOOLEANS = 0 WM_BOOLEANS(WM_COUNT) };
#undef WM_COUNT

/* FMI 3.0 only.  Rows named BASE[1] .. BASE[n] in a row, of one type, causality, variability and initial, are one
 * FMI 3.0 array variable BASE with the value reference of its first row (variables3.c); FMI 3.0 wants event
 * indicators to be variables, so they are one more local Float64 array after the table. */
#define WM3_VR_EVENT_INDICATORS WM_N_VARIABLES
#define WM3_EVENT_INDICATORS_NAME "z"
#define WM3_EVENT_INDICATORS_DESCRIPTION \
    "Event indicators per joint: q - q_min, q_max - q, tau_cmd - tau_min, tau_max - tau_cmd, each 1e-9 of its " \
    "scale lower while past that bound (hysteresis)"

/* The experiment both model descriptions suggest: the Co-Simulation step is h_int's start value, and Model
 * Exchange's tolerance one at which every relative tolerance from 1e-3 to 1e-8 was measured to keep the joints
 * within 1 cm or 0.02 rad of their limits (README, "Model Exchange"). */
#define WM_DEFAULT_EXPERIMENT "<DefaultExperiment startTime=\"0\" stopTime=\"2\" tolerance=\"1e-6\" stepSize=\"1e-4\"/>"

/* {xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx} and the terminating zero. */
#define WM_GUID_SIZE 39

/* The GUID (FMI 2.0) or instantiation token: a hash of this table. */
void wm_guid(char out[WM_GUID_SIZE]);
/* The same hash of the table and then of `variant`, for an FMU whose model description is another view of the
 * table (variables3.h: the FMI 3.0 FMU without arrays); "" gives wm_guid. */
void wm_guid_variant(const char *variant, char out[WM_GUID_SIZE]);

#endif
