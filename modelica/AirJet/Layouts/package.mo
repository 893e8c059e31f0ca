within AirJet;
package Layouts "Nozzle layouts, generated from fmu_build/layouts/*.json"
  annotation(Documentation(info="<html>
<p>Each layout is a package of constants: the number of nozzles M, their centres x, y (m)
and jet axes (0: x, 1: y), and the borders of the active surface. The files are written by
<code>python fmu_build/generate.py</code> from the layout files the FMUs are built from,
and a test checks they are up to date; never edit them by hand.</p>
</html>"));
end Layouts;
