within DIPC.Components;
model PointMass "Point mass under gravity along -z; carries no torque"
  parameter Real m(unit = "kg", min = 0) = 1 "Mass";
  parameter Real g(unit = "m/s2", min = 0) = 9.8 "Gravitational acceleration, pointing down";
  Frame frame "Frame at the mass";
  Real x(unit = "m", start = 0) "Horizontal position";
  Real z(unit = "m", start = 0) "Vertical position";
  Real vx(unit = "m/s", start = 0) "Horizontal velocity";
  Real vz(unit = "m/s", start = 0) "Vertical velocity";
  Real kineticEnergy(unit = "J") "Kinetic energy";
  Real potentialEnergy(unit = "J") "Potential energy, zero at z = 0";
equation
  frame.x = x;
  frame.z = z;
  vx = der(x);
  vz = der(z);
  m*der(vx) = frame.fx;
  m*der(vz) = frame.fz - m*g;
  frame.tau = 0;
  kineticEnergy = 0.5*m*(vx^2 + vz^2);
  potentialEnergy = m*g*z;
end PointMass;
