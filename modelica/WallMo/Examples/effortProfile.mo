within WallMo.Examples;
function effortProfile "Open-loop effort of one joint: a constant, a ramp and a sum of sinusoids"
  input Real t(unit = "s") "Time";
  input Real tau0 "Constant effort";
  input Real ramp "Rate of the ramp, effort per second";
  input Real amp[:] "Amplitudes of the sinusoids";
  input Real freq[size(amp, 1)](each unit = "Hz") "Frequencies of the sinusoids";
  input Real phase[size(amp, 1)](each unit = "rad") "Phases of the sinusoids";
  output Real tau_cmd "Commanded effort tau0 + ramp t + sum_j amp_j sin(2 pi freq_j t + phase_j)";
protected
  constant Real pi = 3.141592653589793 "The circle constant";
algorithm
  tau_cmd := tau0 + ramp*t;
  for j in 1:size(amp, 1) loop
    tau_cmd := tau_cmd + amp[j]*sin(2*pi*freq[j]*t + phase[j]);
  end for;
end effortProfile;
