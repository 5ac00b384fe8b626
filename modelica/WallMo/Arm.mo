within WallMo;
model Arm "WallMo arm: revolute q1, prismatic q2, revolute q3, with actuator clamp and end stops"

  // min and max are the FMU's ranges (fmu_src/variables.h); where the FMU's range is open, a mass (0, 1000] or
  // an actuator bound [-1e5, 0) or (0, 1e5], the FMU refuses the end too.
  // Geometry (Table 2)
  parameter Real a2(unit = "m", min = 0, max = 10) = 0.152 "Offset a2 of Table 1 (Table 2)";
  parameter Real delta_x(unit = "m", min = -10, max = 10) = 0.2262
    "Tool offset along x3, displacement of the panel (Table 2)";
  parameter Real delta_y(unit = "m", min = 0, max = 10) = 1.0
    "Tool offset along y3, elevation of the panel (Table 2)";

  // Bodies (Table 4)
  parameter Real m1(unit = "kg", min = 0, max = 1000) = 9.0 "Mass of link 1 (Table 4)";
  parameter Real m2(unit = "kg", min = 0, max = 1000) = 9.0 "Mass of link 2 (Table 4)";
  parameter Real m3(unit = "kg", min = 0, max = 1000) = 10.0
    "Mass of link 3 without the glass (Table 4 gives 90 kg with glass)";
  parameter Real m_payload(unit = "kg", min = 0, max = 130) = 80.0
    "Mass of the glass panel carried by link 3, 0 to 130 kg";
  parameter Real r1(unit = "m", min = 0, max = 10) = 0.217 "Radius of link 1 (Table 4)";
  parameter Real r2(unit = "m", min = 0, max = 10) = 0.192 "Radius of link 2 (Table 4)";
  parameter Real h1(unit = "m", min = 0, max = 10) = 0.627 "Height of link 1 (Table 4)";
  parameter Real h2(unit = "m", min = 0, max = 10) = 0.5 "Height of link 2 (Table 4)";
  parameter Real w3(unit = "m", min = 0, max = 10) = 0.5 "Width of link 3 (Table 4)";
  parameter Real d3(unit = "m", min = 0, max = 10) = 0.15 "Depth of link 3 (Table 4)";
  parameter Real h3(unit = "m", min = 0, max = 10) = 1.0 "Height of link 3 (Table 4)";
  parameter Real lc1_offset(unit = "m", min = -10, max = 10) = 0.0
    "Offset of link 1's centre of mass along y1 from Table 4's h1/2";
  parameter Real lc2_offset(unit = "m", min = -10, max = 10) = 0.0
    "Offset of link 2's centre of mass along z2 from Table 4's h2/2";
  parameter Real lc3_offset(unit = "m", min = -10, max = 10) = 0.0
    "Offset of link 3's centre of mass along y3 from Table 4's 2 h3/3";
  parameter Real kf[3](unit = {"N.m.s/rad", "N.s/m", "N.m.s/rad"}, each min = 0, each max = 1e4) = {2.0, 2.0, 0.6}
    "Viscous friction of joint i (Table 4)";
  parameter Real g(unit = "m/s2", min = 0, max = 20) = 9.81 "Gravity, acting along -y of the base frame";

  // Joint limits and actuator bounds (Table 3)
  parameter Real q_min[3](unit = {"rad", "m", "rad"},
    min = {-3.141592653589793, 0, -3.141592653589793}, max = {3.141592653589793, 5, 3.141592653589793})
    = {-0.1016, 0.702, 0.0}
    "Lower limit of joint i (Table 3)";
  parameter Real q_max[3](unit = {"rad", "m", "rad"},
    min = {-3.141592653589793, 0, -3.141592653589793}, max = {3.141592653589793, 5, 3.141592653589793})
    = {1.3216, 1.202, 1.5707963267948966}
    "Upper limit of joint i (Table 3)";
  parameter Real tau_min[3](unit = {"N.m", "N", "N.m"}, each min = -1e5, each max = 0) = {-1000.0, -3600.0, -412.0}
    "Lower actuator bound of joint i (Table 3)";
  parameter Real tau_max[3](unit = {"N.m", "N", "N.m"}, each min = 0, each max = 1e5) = {1000.0, 3600.0, 412.0}
    "Upper actuator bound of joint i (Table 3)";

  // End stops
  parameter Real k_stop[3](unit = {"N.m/rad", "N/m", "N.m/rad"}, each min = 0, each max = 1e9) = {1.0e6, 1.0e6, 1.0e6}
    "End-stop stiffness of joint i";
  parameter Real d_stop[3](unit = {"N.m.s/rad", "N.s/m", "N.m.s/rad"}, each min = 0, each max = 1e7)
    = {2.0e4, 2.0e4, 2.0e4}
    "End-stop damping of joint i";

  // Initial state
  parameter Real q_start[3](unit = {"rad", "m", "rad"},
    min = {-3.141592653589793, 0, -3.141592653589793}, max = {3.141592653589793, 5, 3.141592653589793})
    = {0.6, 0.9, 0.9707963267948966}
    "Initial position of joint i";
  parameter Real qd_start[3](unit = {"rad/s", "m/s", "rad/s"},
    min = {-10, -5, -10}, max = {10, 5, 10}) = {0.0, 0.0, 0.0}
    "Initial velocity of joint i";

  // Calculated parameters: the centres of mass from the dimensions (Table 4) and the offsets, and the inertias of
  // Table 4 about them, axis z0
  final parameter Real lc1(unit = "m") = h1/2 + lc1_offset
    "Centre of mass of link 1 along y1: h1/2 + lc1_offset (Table 4: h1/2)";
  final parameter Real lc2(unit = "m") = h2/2 + lc2_offset
    "Centre of mass of link 2 along z2 from frame 2: h2/2 + lc2_offset (Table 4: h2/2)";
  final parameter Real lc3(unit = "m") = 2*h3/3 + lc3_offset
    "Centre of mass of link 3 along y3: 2 h3/3 + lc3_offset (Table 4: 2 h3/3)";
  final parameter Real I1_33(unit = "kg.m2") = m1*r1^2/12
    "Inertia of link 1 about its centre of mass, axis z0: m1 r1^2/12 (Table 4)";
  final parameter Real I2_22(unit = "kg.m2") = m2*(3*r2^2 + h2^2)/12
    "Inertia of link 2 about its centre of mass, axis z0: m2 (3 r2^2 + h2^2)/12 (Table 4)";
  final parameter Real I3_33(unit = "kg.m2") = (m3 + m_payload)*(w3^2 + h3^2)/12
    "Inertia of link 3 with glass about its centre of mass, axis z0: (m3 + m_payload)(w3^2 + h3^2)/12 (Table 4)";

  // Interface
  input Real tau_cmd[3](unit = {"N.m", "N", "N.m"})
    "Commanded effort of joint i (torque of joints 1 and 3, force of joint 2)";
  output Real q[3](unit = {"rad", "m", "rad"}, start = q_start, each fixed = true)
    "Position of joint i";
  output Real qd[3](unit = {"rad/s", "m/s", "rad/s"}, start = qd_start, each fixed = true)
    "Velocity of joint i";
  output Real tau[3](unit = {"N.m", "N", "N.m"})
    "Applied effort of joint i (the command clamped to Table 3)";
  output Real tau_hold[3](unit = {"N.m", "N", "N.m"})
    "Holding effort of joint i, the gravity vector g(q)";
  output Real x(unit = "m") "Tool position x in the base frame, eq. (3)";
  output Real y(unit = "m") "Tool position y (height) in the base frame, eq. (3)";
  output Real theta(unit = "rad") "Tool orientation q1 + q3 - pi/2, eq. (3)";
  output Boolean saturated[3] "Joint i's command is at or beyond its actuator bound";
  output Boolean at_limit[3] "Joint i is past a joint limit, in its end stop";
  Real qdd[3](unit = {"rad/s2", "m/s2", "rad/s2"}) "Acceleration of joint i";

protected
  constant Real pi = 3.141592653589793 "The circle constant";
  final parameter Real m3t(unit = "kg") = m3 + m_payload "Mass of link 3 with the glass";
  final parameter Real k(unit = "kg.m") = m3t*lc3 "First moment of link 3 with the glass, k";
  final parameter Real A(unit = "kg.m2") = I1_33 + I2_22 + I3_33 + m1*lc1^2 + m2*lc2^2
     + m3t*(a2^2 + lc3^2) "Configuration-independent part of M11";
  Real s1 = sin(q[1]) "sin q1";
  Real c1 = cos(q[1]) "cos q1";
  Real s3 = sin(q[3]) "sin q3";
  Real c3 = cos(q[3]) "cos q3";
  Real s13 = sin(q[1] + q[3]) "sin(q1 + q3)";
  Real c13 = cos(q[1] + q[3]) "cos(q1 + q3)";
  Real b(unit = "kg.m") = (m2 + m3t)*q[2] + m2*lc2 "First moment of the slide and link 3 along the boom";
  Real u(unit = "m") = q[2]*c3 - a2*s3 "Shorthand u, du/dq3 = -w";
  Real w(unit = "m") = q[2]*s3 + a2*c3 "Shorthand w";
  Real M[3, 3] "Mass matrix M(q)";
  Real V[3] "Centrifugal and Coriolis efforts V(q, qd)";
  Real F[3] "Viscous friction efforts F(qd)";
  Real tau_stop[3] "End-stop efforts";

equation
  // Equations of motion [eq. 5]: tau + tau_stop = M(q) qdd + V(q, qd) + g(q) + F(qd), that is
  // M(q) der(qd) = tau + tau_stop - V - g - F. (Written through qdd: rumoca 0.10.2 integrates
  // M*der(qd) = ... correctly too, but then reports a wrong value for an alias qdd = der(qd).)
  der(q) = qd;
  der(qd) = qdd;
  M*qdd = tau + tau_stop - V - tau_hold - F;

  // Mass matrix (symmetric)
  M[1, 1] = A + (m2 + m3t)*q[2]^2 + 2*m2*lc2*q[2] + 2*k*u;
  M[1, 2] = m3t*a2 - k*s3;
  M[1, 3] = I3_33 + m3t*lc3^2 + k*u;
  M[2, 2] = m2 + m3t;
  M[2, 3] = -k*s3;
  M[3, 3] = I3_33 + m3t*lc3^2;
  M[2, 1] = M[1, 2];
  M[3, 1] = M[1, 3];
  M[3, 2] = M[2, 3];

  // Centrifugal and Coriolis vector
  V[1] = 2*qd[1]*qd[2]*(b + k*c3) - k*w*(2*qd[1]*qd[3] + qd[3]^2);
  V[2] = -qd[1]^2*b - k*c3*(qd[1] + qd[3])^2;
  V[3] = k*qd[1]*(w*qd[1] + 2*qd[2]*c3);

  // Gravity vector, which is also the holding effort
  tau_hold[1] = g*((b + m1*lc1)*c1 + m3t*a2*s1 + k*c13);
  tau_hold[2] = g*(m2 + m3t)*s1;
  tau_hold[3] = g*k*c13;

  for i in 1:3 loop
    // Viscous friction
    F[i] = kf[i]*qd[i];

    // Actuators: the command clamped to the bounds of Table 3
    tau[i] = min(max(tau_cmd[i], tau_min[i]), tau_max[i]);
    saturated[i] = tau_cmd[i] <= tau_min[i] or tau_cmd[i] >= tau_max[i];

    // End stops: a spring-damper past each joint limit
    tau_stop[i] = if q[i] > q_max[i] then -k_stop[i]*(q[i] - q_max[i]) - d_stop[i]*qd[i]
      elseif q[i] < q_min[i] then -k_stop[i]*(q[i] - q_min[i]) - d_stop[i]*qd[i]
      else 0;
    at_limit[i] = q[i] > q_max[i] or q[i] < q_min[i];
  end for;

  // Tool pose [eq. 3]
  x = a2*s1 + delta_y*c13 + delta_x*s13 + q[2]*c1;
  y = -a2*c1 - delta_x*c13 + delta_y*s13 + q[2]*s1;
  theta = q[1] + q[3] - pi/2;

  annotation (Documentation(info = "<html>
<p>The arm's physics as specified in <code>docs/dynamics.md</code> (equation numbers are those of Sloth and
Pedersen, IFAC 2017). The names, defaults and units of the parameters, the input and the outputs are those of
the FMU's variable table <code>fmu_src/variables.h</code>; the FMU's <code>name[i]</code> is the element
<code>i</code> of the array <code>name</code> here.</p>
<p>The state is (q, qd) and</p>
<pre>  M(q) qdd = tau + tau_stop - V(q, qd) - g(q) - F(qd),   tau = clamp(tau_cmd, tau_min, tau_max)</pre>
<p>with the end stops acting as spring-dampers past the joint limits. The gravity vector g(q) is the output
<code>tau_hold</code>, the effort that holds the arm at rest.</p>
</html>"));
end Arm;
