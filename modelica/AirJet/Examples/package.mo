within AirJet;
package Examples "Scenarios that the tests run both here and in the FMU"
  annotation(Documentation(info="<html>
<p>Each example drives a top-level plant with a fixed valve pattern. The cross-check
(<code>airjet modelica-check</code>) reads each example's parameters and valve commands
from the compiled model, runs the same scenario in the FMU (failures off, same tolerance)
and compares the trajectories.</p>
</html>"));
end Examples;
