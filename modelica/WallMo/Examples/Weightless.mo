within WallMo.Examples;
model Weightless "No gravity, full payload: cosine-like sways of all three joints, strongly coupled"
  extends OpenLoop(
    tau0 = {0.0, 0.0, 0.0},
    amp = [60.0, 20.0; 140.0, 0.0; -15.0, 0.0],
    freq = [0.5, 1.5; 0.8, 1.0; 1.0, 1.0],
    phase = [1.57, 1.57; 1.57, 0.0; 1.57, 0.0],
    arm(g = 0.0));
  annotation (
    experiment(StartTime = 0.0, StopTime = 2.0, Tolerance = 1e-10),
    Documentation(info = "<html>
<p>Gravity off (g = 0) and the default 80 kg glass at the default start pose. Each joint gets a cosine-like
effort, so the arm swings out and back; the Coriolis and centrifugal terms and the off-diagonal inertias couple
the joints. No holding effort is needed, so tau0 = 0.</p>
</html>"));
end Weightless;
