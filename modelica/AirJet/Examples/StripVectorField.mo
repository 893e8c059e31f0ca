within AirJet.Examples;
model StripVectorField "Two seconds under the stabilization vector field on the strip, x and theta locked"
  parameter Real y_g(unit="m") = 9.5e-3 "Target position (the middle of the strip)";
  AirJet.Strip plant(y0=6e-3, lock_x=true, lock_theta=true) "The object starts 3.5 mm south of the target";
equation
  // y-jets blow towards y_g, x-jets stay closed (the field of the paper's figure 5)
  plant.valve = {if AirJet.Layouts.Strip.axis[i] == 1 then (if AirJet.Layouts.Strip.y[i] < y_g then 1 else -1) else 0
    for i in 1:plant.M};
  plant.disturbance_fx = 0;
  plant.disturbance_fy = 0;
  annotation(experiment(StopTime=2, Interval=0.01), Documentation(info="<html>
<p>The static programmable vector field of the stabilization task: every jet along y
points to the target y_g, the jets across stay closed. The object oscillates around the
target; x and theta are locked as in the task.</p>
</html>"));
end StripVectorField;
