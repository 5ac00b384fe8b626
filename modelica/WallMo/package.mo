within;
package WallMo "WallMo: a 3-joint planar wall-mounting robot arm (revolute q1, prismatic q2, revolute q3)"
  annotation (
    version = "0.1.0",
    Documentation(info = "<html>
<p>The arm of Sloth and Pedersen, IFAC 2017, as the human-readable physics specification of the WallMo
co-simulation toolkit. <code>WallMo.Arm</code> has the same parameters, input and outputs as the FMU
(<code>fmu_src/variables.h</code>) and the equations of <code>docs/dynamics.md</code>.
<code>WallMo.Examples</code> drives it with open-loop effort profiles.</p>
<p>The package has no dependency on the Modelica Standard Library.</p>
</html>"));
end WallMo;
