within WallMo;
package Examples "The arm driven by open-loop effort profiles"
  annotation (Documentation(info = "<html>
<p>Each example drives <code>WallMo.Arm</code> with an open-loop effort profile, a function of time only:
per joint a constant near the holding effort at the start pose, a ramp and two sinusoids
(<code>effortProfile</code>). The coefficients are parameters of the examples (<code>OpenLoop</code>), so
the tests read them from here and drive the FMU with the same profiles. Every example stays inside the
actuator bounds and clear of the end stops over its run.</p>
</html>"));
end Examples;
