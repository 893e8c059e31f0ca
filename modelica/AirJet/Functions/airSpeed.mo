within AirJet.Functions;
function airSpeed "Eq. (3): signed air speed along the jet direction at distance d from the nozzle"
  input Units.Length d "Signed distance from the nozzle centre along the jet direction";
  input Units.Velocity v_jet "Speed of the main jet at the nozzle (5500 mm/s)";
  input Units.Area c_jet "The main jet decays as exp(-d^2/c_jet) (3.38 mm2)";
  input Units.Velocity v_counter "Speed of the counter-jet at the nozzle (1000 mm/s)";
  input Units.Area c_counter "The counter-jet decays as exp(-d^2/c_counter) (0.08 mm2)";
  output Units.Velocity v "Air speed along the jet direction (negative: the counter-jet)";
algorithm
  if d >= 0 then
    v := v_jet*exp(-d^2/c_jet);
  else
    v := -v_counter*exp(-d^2/c_counter);
  end if;
  annotation(Documentation(info="<html>
<p>Eq. (3) for an open valve, with sgn(a) taken out: the caller multiplies by the jet
direction j = sgn(a) e. For d &ge; 0 the main jet, for d &lt; 0 the slight counter-jet
that blows the other way.</p>
</html>"));
end airSpeed;
