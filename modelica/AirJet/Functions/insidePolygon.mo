within AirJet.Functions;
function insidePolygon "True when a point lies inside the object's polygon (boundary included)"
  input Units.Length px "x of the point";
  input Units.Length py "y of the point";
  input Units.Length gx "x of the object's centre G";
  input Units.Length gy "y of the object's centre G";
  input Units.Angle theta "Orientation of the object";
  input Units.Length R "Circumradius";
  input Integer N "Number of faces";
  output Boolean inside "True when the point is inside or on the boundary";
protected
  constant Real pi = 3.14159265358979323846;
  Real ang "Angle of a face's outward normal";
  Real vx "x of the face's first vertex";
  Real vy "y of the face's first vertex";
algorithm
  inside := (px - gx)^2 + (py - gy)^2 <= R^2;
  if inside then
    for n in 0:N - 1 loop
      ang := theta + pi*(2*n + 1)/N;
      vx := gx + R*cos(theta + 2*pi*n/N);
      vy := gy + R*sin(theta + 2*pi*n/N);
      if (px - vx)*cos(ang) + (py - vy)*sin(ang) > 0 then
        inside := false;
      end if;
    end for;
  end if;
  annotation(Documentation(info="<html>
<p>A point is inside the convex polygon when it is on the inner side of every face. Used
for the reading of eq. (4) that a nozzle whose centre lies under the object gives no
thrust.</p>
</html>"));
end insidePolygon;
