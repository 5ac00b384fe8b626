within WallMo.Examples;
partial model OpenLoop "The arm driven by one open-loop effort profile per joint"
  parameter Real tau0[3] "Constant effort of joint i, near its holding effort at the start pose";
  parameter Real ramp[3] = zeros(3) "Rate of the ramp of joint i's effort, per second";
  parameter Real amp[3, 2] = zeros(3, 2) "Amplitudes of joint i's two sinusoids";
  parameter Real freq[3, 2](each unit = "Hz") = ones(3, 2) "Frequencies of joint i's two sinusoids";
  parameter Real phase[3, 2](each unit = "rad") = zeros(3, 2) "Phases of joint i's two sinusoids";
  WallMo.Arm arm "The arm";
equation
  for i in 1:3 loop
    arm.tau_cmd[i] = effortProfile(time, tau0[i], ramp[i], amp[i, :], freq[i, :], phase[i, :]);
  end for;
end OpenLoop;
