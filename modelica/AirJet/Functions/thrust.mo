within AirJet.Functions;
function thrust "Eqs. (1), (2), (4), (5): thrust force and torque of all open nozzles on the object"
  input Units.Length gx "x of the object's centre G";
  input Units.Length gy "y of the object's centre G";
  input Units.Angle theta "Orientation of the object";
  input Units.Velocity vox "x-speed of the object";
  input Units.Velocity voy "y-speed of the object";
  input Units.Length nozzle_x[:] "x of the nozzle centres";
  input Units.Length nozzle_y[size(nozzle_x, 1)] "y of the nozzle centres";
  input Integer nozzle_axis[size(nozzle_x, 1)] "Jet axis of each nozzle: 0 x, 1 y";
  input Real valve[size(nozzle_x, 1)] "Valve commands a_i in {-1, 0, +1}";
  input Integer N "Number of faces of the polygon";
  input Units.Length R "Circumradius of the object";
  input Units.Length l "Thickness of the object";
  input Units.Density rho "Air density";
  input Real Cx "Drag coefficient";
  input Units.Velocity v_jet "Eq. (3): speed of the main jet";
  input Units.Area c_jet "Eq. (3): decay of the main jet";
  input Units.Velocity v_counter "Eq. (3): speed of the counter-jet";
  input Units.Area c_counter "Eq. (3): decay of the counter-jet";
  input Units.Length reach "Faces farther than this along the jet get no thrust";
  input Units.Length opening "Lateral span of a nozzle's opening";
  output Units.Force Fx "Thrust force F_T along x, eq. (4)";
  output Units.Force Fy "Thrust force F_T along y, eq. (4)";
  output Units.Torque Mz "Thrust torque M_FT about z, eq. (5)";
protected
  constant Real pi = 3.14159265358979323846;
  Real ex "Jet axis, x component";
  Real ey "Jet axis, y component";
  Real jx "Jet direction sgn(a) e, x component";
  Real jy "Jet direction sgn(a) e, y component";
  Real ox "Outward normal of the face, x component";
  Real oy "Outward normal of the face, y component";
  Real oj "o . j";
  Real ax "First vertex of the face, x";
  Real ay "First vertex of the face, y";
  Real bx "Second vertex of the face, x";
  Real by "Second vertex of the face, y";
  Real ta "Lateral coordinate of the first vertex";
  Real tb "Lateral coordinate of the second vertex";
  Real lo "Lower end of the wet span";
  Real hi "Upper end of the wet span";
  Real f "Position of P along the face, 0 .. 1";
  Real px "P, x";
  Real py "P, y";
  Real d "Signed distance from the nozzle to P along j";
  Real vair "Signed air speed along j at P";
  Real v "Relative speed along the inward normal, eq. (2)";
  Real mag "Magnitude of the elementary force, eq. (1)";
  Boolean hit "The jet or the counter-jet reaches the face";
algorithm
  Fx := 0;
  Fy := 0;
  Mz := 0;
  for i in 1:size(nozzle_x, 1) loop
    if valve[i] <> 0 then
      ex := if nozzle_axis[i] == 0 then 1 else 0;
      ey := 1 - ex;
      jx := sign(valve[i])*ex;
      jy := sign(valve[i])*ey;
      // cull: the object's circumcircle must meet the jet's band, and the nozzle must be uncovered
      if abs(-(gx - nozzle_x[i])*ey + (gy - nozzle_y[i])*ex) < R + opening/2
          and abs((gx - nozzle_x[i])*ex + (gy - nozzle_y[i])*ey) <= reach + R
          and not insidePolygon(nozzle_x[i], nozzle_y[i], gx, gy, theta, R, N) then
        for n in 0:N - 1 loop
          ox := cos(theta + pi*(2*n + 1)/N);
          oy := sin(theta + pi*(2*n + 1)/N);
          oj := ox*jx + oy*jy;
          if oj <> 0 then
            ax := gx + R*cos(theta + 2*pi*n/N);
            ay := gy + R*sin(theta + 2*pi*n/N);
            bx := gx + R*cos(theta + 2*pi*(n + 1)/N);
            by := gy + R*sin(theta + 2*pi*(n + 1)/N);
            // lateral direction t = (-ey, ex)
            ta := -(ax - nozzle_x[i])*ey + (ay - nozzle_y[i])*ex;
            tb := -(bx - nozzle_x[i])*ey + (by - nozzle_y[i])*ex;
            lo := max(min(ta, tb), -opening/2);
            hi := min(max(ta, tb), opening/2);
            if hi > lo then
              f := (0.5*(lo + hi) - ta)/(tb - ta);
              px := ax + f*(bx - ax);
              py := ay + f*(by - ay);
              d := (px - nozzle_x[i])*jx + (py - nozzle_y[i])*jy;
              hit := abs(d) <= reach and ((d >= 0 and oj < 0) or (d < 0 and oj > 0));
              if hit then
                vair := airSpeed(d, v_jet, c_jet, v_counter, c_counter);
                v := -(vair*jx - vox)*ox - (vair*jy - voy)*oy;
                if v > 0 then
                  mag := 0.5*rho*Cx*(hi - lo)*l*v^2;
                  Fx := Fx - mag*ox;
                  Fy := Fy - mag*oy;
                  Mz := Mz + (px - gx)*(-mag*oy) - (py - gy)*(-mag*ox);
                end if;
              end if;
            end if;
          end if;
        end for;
      end if;
    end if;
  end for;
  annotation(Documentation(info="<html>
<p>For each open nozzle i (jet axis e, jet direction j = sgn(a) e) and each face n of the
polygon: the wet span is the overlap of the opening's lateral span with the face's
lateral extent, the wet area s = span &middot; l, P the face's point at the middle of
the span and d = (P - c<sub>i</sub>) &middot; j. The main jet (d &ge; 0) hits faces that
face the flow (o &middot; j &lt; 0), the counter-jet (d &lt; 0) those that face it
(o &middot; j &gt; 0), within |d| &le; reach. The relative speed
v = (v<sub>air</sub> j - v<sub>obj</sub>) &middot; u with u = -o (eq. 2); only v &gt; 0
pushes: f = 1/2 rho C<sub>x</sub> s v<sup>2</sup> u (eq. 1), summed into the force
(eq. 4) and the torque about G (eq. 5). A nozzle whose centre lies under the object gives
nothing.</p>
</html>"));
end thrust;
