within AirJet;
package Units "SI types of the AirJet package (a subset of Modelica.Units.SI, with the display units of the FMU)"
  type Length = Real(final quantity="Length", final unit="m", displayUnit="mm") "Length";
  type Area = Real(final quantity="Area", final unit="m2", displayUnit="mm2") "Area";
  type Velocity = Real(final quantity="Velocity", final unit="m/s", displayUnit="mm/s") "Velocity";
  type Angle = Real(final quantity="Angle", final unit="rad", displayUnit="deg") "Angle";
  type AngularVelocity = Real(final quantity="AngularVelocity", final unit="rad/s") "Angular velocity";
  type Mass = Real(final quantity="Mass", final unit="kg", min=0) "Mass";
  type MomentOfInertia = Real(final quantity="MomentOfInertia", final unit="kg.m2") "Moment of inertia";
  type Density = Real(final quantity="Density", final unit="kg/m3", displayUnit="kg/m3", min=0) "Density";
  type DynamicViscosity = Real(final quantity="DynamicViscosity", final unit="Pa.s", min=0) "Dynamic viscosity";
  type Force = Real(final quantity="Force", final unit="N") "Force";
  type Torque = Real(final quantity="Torque", final unit="N.m") "Torque";
  annotation(Documentation(info="<html>
<p>The SI types the package needs, defined here so that it does not depend on the
Modelica Standard Library (the compiler used for the checks, rumoca, runs without it).
Their names, quantities and units are those of <code>Modelica.Units.SI</code>.</p>
</html>"));
end Units;
