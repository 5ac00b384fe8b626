within WallMo.Examples;
model EmptyArmSway "Gravity, no glass: the holding effort of a low start pose plus small sinusoids"
  extends OpenLoop(
    tau0 = {297.89, 18.61, 61.43},
    amp = [-1.7, -3.9; 8.5, -4.5; -0.9, 0.6],
    freq = [2.4, 2.5; 2.0, 2.3; 2.9, 2.6],
    phase = [2.38, 3.61; 5.79, 4.87; 5.93, 2.02],
    arm(m_payload = 0.0, q_start = {0.1, 1.0, 0.25}));
  annotation (
    experiment(StartTime = 0.0, StopTime = 2.0, Tolerance = 1e-10),
    Documentation(info = "<html>
<p>Gravity on, no glass, and the start pose q = (0.1, 1.0, 0.25). Gravity makes every pose of this arm an
inverted pendulum: held at rest, the arm's fastest mode grows at about 3.8 1/s here, the least among the poses
clear of the stops, against 8.5 1/s at the default pose with the 80 kg glass, too fast for a 2 s open-loop run.
tau0 is the holding effort g(q_start) rounded to 0.01 N.m and N; the sinusoids make the arm sway while it
slowly falls, and it stays clear of the end stops for the 2 s.</p>
</html>"));
end EmptyArmSway;
