within AirJet;
package Interfaces "Partial models of the plant"
  annotation(Documentation(info="<html>
<p>The plant's dynamics for any nozzle layout; the layouts' top-level models extend it.</p>
</html>"));
end Interfaces;
