within AirJet.Interfaces;
partial model PartialPlant "Object levitating over a nozzle array: eqs. (6)-(7) driven by the thrust of eqs. (1)-(5)"
  // the layout (set by the top-level models from AirJet.Layouts)
  parameter Integer M "Number of nozzles";
  parameter Units.Length nozzle_x[M] "x of the nozzle centres";
  parameter Units.Length nozzle_y[M] "y of the nozzle centres";
  parameter Integer nozzle_axis[M] "Jet axis of each nozzle: 0 x, 1 y";
  // appendix A
  parameter Units.Mass m(min=0) = 6.6e-6 "Object's mass m (appendix A: 6.6e-3 g)";
  parameter Units.MomentOfInertia J(min=0) = 5e-11 "Object's moment of inertia J about z (appendix A: 0.05 g.mm2)";
  parameter Real Cx(min=0) = 1.11 "Drag coefficient C_x of eq. (1)";
  parameter Units.Density rho = 1.3 "Air density rho of eq. (1)";
  parameter Units.DynamicViscosity eta = 1.81e-5 "Air viscosity eta of eq. (6)";
  parameter Units.Length K(min=0) = 2.75e-3 "Geometric viscosity coefficient K of eq. (6), read as a length (appendix A: 2.75, unit not given; read as mm)";
  parameter Units.Length l(min=0) = 0.25e-3 "Object's thickness l (height of each face)";
  // the object and the jets
  parameter Units.Length R(min=0) = 1e-3 "Object's circumradius (the cylinder of 2 mm diameter)";
  parameter Integer N(min=3, max=64) = 21 "Number of faces of the polygon that models the object";
  parameter Units.Velocity v_jet(min=0) = 5.5 "Eq. (3): speed of the main jet at the nozzle (5500 mm/s)";
  parameter Units.Area c_jet(min=0) = 3.38e-6 "Eq. (3): the main jet decays as exp(-d^2/c_jet) (3.38 mm2)";
  parameter Units.Velocity v_counter(min=0) = 1.0 "Eq. (3): speed of the counter-jet at the nozzle (1000 mm/s)";
  parameter Units.Area c_counter(min=0) = 0.08e-6 "Eq. (3): the counter-jet decays as exp(-d^2/c_counter) (0.08 mm2)";
  parameter Units.Length reach(min=0) = 5e-3 "Faces farther than this from a nozzle along its jet get no thrust from it";
  parameter Units.Length nozzle_opening(min=0) = 1e-3 "Lateral span of a nozzle's opening (the wet area's width)";
  // initial state and locks
  parameter Units.Length x0 "Initial x of the object's centre G";
  parameter Units.Length y0 "Initial y of the object's centre G";
  parameter Units.Angle theta0 = 0 "Initial orientation of the object";
  parameter Units.Velocity vx0 = 0 "Initial x-speed of the object (ignored when lock_x)";
  parameter Units.Velocity vy0 = 0 "Initial y-speed of the object (ignored when lock_y)";
  parameter Units.AngularVelocity omega0 = 0 "Initial angular speed of the object (ignored when lock_theta)";
  parameter Boolean lock_x = false "Lock the x degree of freedom (x stays x0, vx = 0)";
  parameter Boolean lock_y = false "Lock the y degree of freedom (y stays y0, vy = 0)";
  parameter Boolean lock_theta = false "Lock the rotation (theta stays theta0, omega = 0)";

  input Real valve[M](each min=-1, each max=1) "Valve a_i of each nozzle: +1 blows towards +axis, -1 towards -axis, 0 closed";
  input Units.Force disturbance_fx "External disturbance force along x (perturbations)";
  input Units.Force disturbance_fy "External disturbance force along y (perturbations)";

  output Units.Length x(start=x0, fixed=true) "x of the object's centre G";
  output Units.Length y(start=y0, fixed=true) "y of the object's centre G";
  output Units.Angle theta(start=theta0, fixed=true) "Orientation of the object";
  output Units.Velocity vx(start=if lock_x then 0 else vx0, fixed=true) "x-speed of the object";
  output Units.Velocity vy(start=if lock_y then 0 else vy0, fixed=true) "y-speed of the object";
  output Units.AngularVelocity omega(start=if lock_theta then 0 else omega0, fixed=true) "Angular speed of the object";
  output Units.Force F_Tx "Thrust force F_T of eq. (4) along x";
  output Units.Force F_Ty "Thrust force F_T of eq. (4) along y";
  output Units.Torque M_T "Thrust torque M_FT of eq. (5) about z";
equation
  (F_Tx, F_Ty, M_T) = Functions.thrust(x, y, theta, vx, vy, nozzle_x, nozzle_y, nozzle_axis, valve,
    N, R, l, rho, Cx, v_jet, c_jet, v_counter, c_counter, reach, nozzle_opening);
  // eq. (7) with the viscous force of eq. (6); a locked degree of freedom does not move
  der(x) = if lock_x then 0 else vx;
  der(y) = if lock_y then 0 else vy;
  der(theta) = if lock_theta then 0 else omega;
  m*der(vx) = if lock_x then 0 else F_Tx + disturbance_fx - K*eta*vx;
  m*der(vy) = if lock_y then 0 else F_Ty + disturbance_fy - K*eta*vy;
  J*der(omega) = if lock_theta then 0 else M_T;
  annotation(Documentation(info="<html>
<p>The motion of the object's centre G = (x, y) and orientation theta under the thrust of
the open nozzles (eqs. 1-5, <a href=\"modelica://AirJet.Functions.thrust\">Functions.thrust</a>),
the viscous force -K eta v of eq. (6) and an external disturbance force:</p>
<pre>
  m x''     = F_T . x - K eta x' + disturbance_fx
  m y''     = F_T . y - K eta y' + disturbance_fy
  J theta'' = M_FT . z
</pre>
<p>Parameters, defaults and readings are those of the FMU (<code>fmu_build/MODEL.md</code>):
K is read as a length (2.75 mm), J = 0.05 g mm<sup>2</sup>. The locks freeze a degree of
freedom (its rate is 0 and it keeps its initial value), as the stabilization task does for
x and theta on the strip. Not modelled: actuator failures and gain dispersion (the FMU's
<code>failure_probability</code> and <code>gain_dispersion</code> must be 0 to compare).</p>
</html>"));
end PartialPlant;
