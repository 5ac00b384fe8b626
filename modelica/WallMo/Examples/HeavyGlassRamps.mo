within WallMo.Examples;
model HeavyGlassRamps "No gravity, the heaviest glass: ramps and sinusoids from a folded start pose"
  extends OpenLoop(
    tau0 = {0.0, 0.0, 0.0},
    ramp = {11.0, 19.0, -2.0},
    amp = [52.0, 38.0; -5.0, -167.0; 2.0, -10.0],
    freq = [2.5, 2.2; 1.5, 1.8; 2.0, 2.4],
    phase = [4.24, 2.63; 1.07, 5.11; 0.64, 0.26],
    arm(g = 0.0, m_payload = 130.0, q_start = {0.3, 0.85, 1.0}));
  annotation (
    experiment(StartTime = 0.0, StopTime = 2.5, Tolerance = 1e-10),
    Documentation(info = "<html>
<p>Gravity off (g = 0), the heaviest glass of the paper (130 kg) and the start pose q = (0.3, 0.85, 1.0).
Every joint gets a slow ramp and two sinusoids at different frequencies.</p>
</html>"));
end HeavyGlassRamps;
