within AirJet.Examples;
model CounterJetBounce "An object drifting slowly into a nozzle's counter-jet bounces back"
  parameter Integer jet = 43 "The nozzle that blows: valve[43], the x-jet at (6.75, 6.75) mm";
  AirJet.Surface plant(x0=5.25e-3, y0=6.75e-3, vx0=2e-3) "Its east face 0.5 mm behind the nozzle, drifting east at 2 mm/s";
equation
  plant.valve = {if i == jet then 1 else 0 for i in 1:plant.M};
  plant.disturbance_fx = 0;
  plant.disturbance_fy = 0;
  annotation(experiment(StopTime=1.5, Interval=0.01), Documentation(info="<html>
<p>Nozzle 43 blows east; the object west of it drifts east at 2 mm/s into the slight
counter-jet that blows west (eq. 3, d &lt; 0), stops short of the nozzle and bounces back,
as the paper describes for objects moving slowly along the jet.</p>
</html>"));
end CounterJetBounce;
