within AirJet;
model Surface "Causal plant on the 'surface' layout: 96 valve inputs, state outputs (generated from fmu_build/layouts/surface.json: do not edit)"
  extends Interfaces.PartialPlant(
    final M=96,
    final nozzle_x=Layouts.Surface.x,
    final nozzle_y=Layouts.Surface.y,
    final nozzle_axis=Layouts.Surface.axis,
    x0=0.0075,
    y0=0.0075);
  annotation(Documentation(info="<html>
<p>The plant on the nozzles of <a href=\"modelica://AirJet.Layouts.Surface\">Layouts.Surface</a>,
with the same interface as the FMU AirJetSurface: inputs <code>valve[1..96]</code>
and the disturbance force, outputs x, y, theta, vx, vy, omega and the thrust. A causal
wrapper in the manner of the Modelica Standard Library's <code>DirectMass</code> examples,
so that a Modelica tool can export it as an FMU.</p>
</html>"));
end Surface;
