within DIPC;
partial model CartDoublePendulum
  "Cart with a double pendulum of point masses on massless links, from d'Alembert's principle"
  parameter Real m1(unit = "kg", min = 0) = 1 "Mass of the cart";
  parameter Real m2(unit = "kg", min = 0) = 1 "Point mass at the tip of link 1";
  parameter Real m3(unit = "kg", min = 0) = 1 "Point mass at the tip of link 2";
  parameter Real l1(unit = "m", min = 0) = 1 "Length of link 1 (massless)";
  parameter Real l2(unit = "m", min = 0) = 1 "Length of link 2 (massless)";
  parameter Real g(unit = "m/s2", min = 0) = 9.8 "Gravitational acceleration, pointing down";
  parameter Real up(unit = "1") = 1
    "+1: angles from the upward vertical (inverted pendulum); -1: from the downward vertical (gantry crane)";

  input Real F(unit = "N", start = 0) "Horizontal force on the cart";
  input Real T1(unit = "N.m", start = 0) "Torque at joint 1, from the cart on link 1";
  input Real T2(unit = "N.m", start = 0) "Torque at joint 2, from link 1 on link 2";

  output Real x(unit = "m", start = 0, fixed = true) "Cart position on the rail";
  output Real theta1(unit = "rad", start = 0, fixed = true) "Angle of link 1 from the vertical";
  output Real theta2(unit = "rad", start = 0, fixed = true) "Angle of link 2 relative to link 1";
  output Real v(unit = "m/s", start = 0, fixed = true) "Cart velocity";
  output Real omega1(unit = "rad/s", start = 0, fixed = true) "Angular velocity of link 1";
  output Real omega2(unit = "rad/s", start = 0, fixed = true) "Angular velocity of link 2 relative to link 1";

  output Real xm1(unit = "m") "Horizontal position of the cart";
  output Real zm1(unit = "m") "Vertical position of the cart (the rail is at height 0)";
  output Real xm2(unit = "m") "Horizontal position of mass m2";
  output Real zm2(unit = "m") "Vertical position of mass m2 above the rail";
  output Real xm3(unit = "m") "Horizontal position of mass m3";
  output Real zm3(unit = "m") "Vertical position of mass m3 above the rail";
  output Real kineticEnergy(unit = "J") "Kinetic energy of the three masses";
  output Real potentialEnergy(unit = "J") "Gravitational potential energy, zero at the rail";
  output Real totalEnergy(unit = "J") "Sum of kinetic and potential energy";

protected
  Real vxm2(unit = "m/s") "Horizontal velocity of mass m2";
  Real vzm2(unit = "m/s") "Vertical velocity of mass m2";
  Real vxm3(unit = "m/s") "Horizontal velocity of mass m3";
  Real vzm3(unit = "m/s") "Vertical velocity of mass m3";
  Real axm1(unit = "m/s2") "Horizontal acceleration of the cart";
  Real axm2(unit = "m/s2") "Horizontal acceleration of mass m2";
  Real azm2(unit = "m/s2") "Vertical acceleration of mass m2";
  Real axm3(unit = "m/s2") "Horizontal acceleration of mass m3";
  Real azm3(unit = "m/s2") "Vertical acceleration of mass m3";
equation
  der(x) = v;
  der(theta1) = omega1;
  der(theta2) = omega2;

  // Kinematics of the masses: positions, and their first and second time derivatives.
  xm1 = x;
  zm1 = 0;
  xm2 = x + l1*sin(theta1);
  zm2 = up*l1*cos(theta1);
  xm3 = xm2 + l2*sin(theta1 + theta2);
  zm3 = zm2 + up*l2*cos(theta1 + theta2);
  vxm2 = v + l1*cos(theta1)*omega1;
  vzm2 = -up*l1*sin(theta1)*omega1;
  vxm3 = vxm2 + l2*cos(theta1 + theta2)*(omega1 + omega2);
  vzm3 = vzm2 - up*l2*sin(theta1 + theta2)*(omega1 + omega2);
  axm1 = der(v);
  axm2 = axm1 + l1*(cos(theta1)*der(omega1) - sin(theta1)*omega1^2);
  azm2 = -up*l1*(sin(theta1)*der(omega1) + cos(theta1)*omega1^2);
  axm3 = axm2 + l2*(cos(theta1 + theta2)*(der(omega1) + der(omega2)) - sin(theta1 + theta2)*(omega1 + omega2)^2);
  azm3 = azm2 - up*l2*(sin(theta1 + theta2)*(der(omega1) + der(omega2)) + cos(theta1 + theta2)*(omega1 + omega2)^2);

  // d'Alembert: the inertia and gravity forces on the masses, projected on the virtual
  // displacement of each generalised coordinate, balance its generalised force.
  m1*axm1 + m2*axm2 + m3*axm3 = F;
  m2*(axm2*l1*cos(theta1) - (azm2 + g)*up*l1*sin(theta1))
    + m3*(axm3*(l1*cos(theta1) + l2*cos(theta1 + theta2))
    - (azm3 + g)*up*(l1*sin(theta1) + l2*sin(theta1 + theta2))) = T1;
  m3*(axm3*l2*cos(theta1 + theta2) - (azm3 + g)*up*l2*sin(theta1 + theta2)) = T2;

  kineticEnergy = 0.5*(m1*v^2 + m2*(vxm2^2 + vzm2^2) + m3*(vxm3^2 + vzm3^2));
  potentialEnergy = g*(m1*zm1 + m2*zm2 + m3*zm3);
  totalEnergy = kineticEnergy + potentialEnergy;
  annotation(Documentation(info = "<html>
<p>Positions of the masses (x horizontal, z vertical, rail at z = 0):
cart (x, 0); m2 at (x + l1 sin(theta1), up l1 cos(theta1)); m3 at m2 + (l2 sin(theta1 + theta2),
up l2 cos(theta1 + theta2)). With up = +1 the links point up (inverted pendulum, upright
equilibrium unstable); with up = -1 they hang below the rail (gantry crane), which is the hand
derivation's case of reversed gravity.</p>
<p>For each generalised coordinate q, d'Alembert's principle sums m_i (a_i - g_vec) . dr_i/dq over
the masses and equates it to the generalised force: F for x, T1 for theta1, T2 for theta2.</p>
</html>"));
end CartDoublePendulum;
