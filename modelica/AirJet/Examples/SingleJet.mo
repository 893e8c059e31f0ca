within AirJet.Examples;
model SingleJet "One open nozzle pushing a resting object east"
  parameter Integer jet = 43 "The nozzle that blows: valve[43], the x-jet at (6.75, 6.75) mm";
  AirJet.Surface plant(x0=8.75e-3, y0=6.75e-3) "The object starts at rest 2 mm east of the nozzle";
equation
  plant.valve = {if i == jet then 1 else 0 for i in 1:plant.M};
  plant.disturbance_fx = 0;
  plant.disturbance_fy = 0;
  annotation(experiment(StopTime=0.5, Interval=0.01), Documentation(info="<html>
<p>Nozzle 43 blows east (valve +1); the object, 2 mm east of it, is pushed away by the
main jet of eq. (3) and coasts off with a very weak viscous damping.</p>
</html>"));
end SingleJet;
