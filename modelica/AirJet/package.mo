within;
package AirJet "Distributed-air-jet MEMS micromanipulator: the plant of Matignon et al., eqs. (1)-(7)"
  annotation(Documentation(info="<html>
<p>The plant of the AirJet project as Modelica: a millimetre-sized part levitating on an
array of micro-nozzles whose oriented air jets push it across the surface (Matignon,
Laurent, Le Fort-Piat and Chapuis, <em>Designing decentralized controllers for
distributed-air-jet MEMS-based micromanipulators by reinforcement learning</em>,
section 2.2 and appendix A).</p>
<p>The same equations as the project's FMUs (<code>fmu_build/</code>), with the same
parameter names, defaults and readings (<code>fmu_build/MODEL.md</code>); the tests
simulate both and compare them. <b>Not modelled here</b>: the random actuator failures
and the per-nozzle gain dispersion of the FMU (run the FMU with
<code>failure_probability = 0</code> and <code>gain_dispersion = 0</code> to compare),
and the detectors.</p>
<ul>
<li><a href=\"modelica://AirJet.Surface\">Surface</a> and
<a href=\"modelica://AirJet.Strip\">Strip</a>: causal top-level models (valve inputs,
state outputs), ready for FMU export.</li>
<li><a href=\"modelica://AirJet.Interfaces.PartialPlant\">Interfaces.PartialPlant</a>:
the dynamics of eqs. (6)-(7) for any layout.</li>
<li><a href=\"modelica://AirJet.Functions.thrust\">Functions.thrust</a>: eqs. (1)-(5).</li>
<li><a href=\"modelica://AirJet.Layouts\">Layouts</a>: nozzle positions and jet axes,
generated from <code>fmu_build/layouts/*.json</code>.</li>
</ul>
<p>The valve commands are Real inputs in {-1, 0, +1} (the FMU's are Integer): the
Modelica compiler the project checks with (rumoca 0.10) cannot pass Integer input arrays
to functions.</p>
</html>"));
end AirJet;
