model DampedOscillator "Mass on a spring and damper, driven by a force: an unrelated model for the generic pipeline"
  parameter Real mass(unit = "kg") = 2 "Oscillating mass";
  parameter Real stiffness(unit = "N/m") = 8 "Spring stiffness";
  parameter Real damping(unit = "N.s/m") = 0.4 "Viscous damping coefficient";
  input Real force(unit = "N", start = 0) "External force";
  output Real position(unit = "m", start = 1, fixed = true) "Displacement from rest";
  Real velocity(unit = "m/s", start = 0, fixed = true) "Velocity";
  output Real springForce(unit = "N") "Force of the spring on the mass";
equation
  der(position) = velocity;
  mass*der(velocity) = springForce - damping*velocity + force;
  springForce = -stiffness*position;
  annotation(experiment(StopTime = 5, Tolerance = 1e-10));
end DampedOscillator;
