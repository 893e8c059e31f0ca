within AirJet;
model Strip "Causal plant on the 'strip' layout: 38 valve inputs, state outputs (generated from fmu_build/layouts/strip.json: do not edit)"
  extends Interfaces.PartialPlant(
    final M=38,
    final nozzle_x=Layouts.Strip.x,
    final nozzle_y=Layouts.Strip.y,
    final nozzle_axis=Layouts.Strip.axis,
    x0=0.001,
    y0=0.0095);
  annotation(Documentation(info="<html>
<p>The plant on the nozzles of <a href=\"modelica://AirJet.Layouts.Strip\">Layouts.Strip</a>,
with the same interface as the FMU AirJetStrip: inputs <code>valve[1..38]</code>
and the disturbance force, outputs x, y, theta, vx, vy, omega and the thrust. A causal
wrapper in the manner of the Modelica Standard Library's <code>DirectMass</code> examples,
so that a Modelica tool can export it as an FMU.</p>
</html>"));
end Strip;
