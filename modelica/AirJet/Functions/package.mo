within AirJet;
package Functions "Eqs. (1)-(5): the air jets' thrust on the object"
  annotation(Documentation(info="<html>
<p>Functions of the thrust model. The object is a regular polygon of <code>N</code> faces
and circumradius <code>R</code> turned by theta: vertex k at angle
theta + 2 pi k / N, face n from vertex n to n + 1 with outward normal at
theta + pi (2n + 1) / N. Readings as in <code>fmu_build/MODEL.md</code>.</p>
</html>"));
end Functions;
