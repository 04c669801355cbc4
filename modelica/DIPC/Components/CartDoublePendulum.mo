within DIPC.Components;
partial model CartDoublePendulum "Cart on a rail with a double pendulum of point masses on massless links, assembled from components"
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

  output Real x(unit = "m", start = 0, fixed = true, stateSelect = StateSelect.always) "Cart position on the rail";
  output Real theta1(unit = "rad", start = 0, fixed = true, stateSelect = StateSelect.always) "Angle of link 1 from the vertical";
  output Real theta2(unit = "rad", start = 0, fixed = true, stateSelect = StateSelect.always) "Angle of link 2 relative to link 1";
  output Real v(unit = "m/s", start = 0, fixed = true, stateSelect = StateSelect.always) "Cart velocity";
  output Real omega1(unit = "rad/s", start = 0, fixed = true, stateSelect = StateSelect.always) "Angular velocity of link 1";
  output Real omega2(unit = "rad/s", start = 0, fixed = true, stateSelect = StateSelect.always) "Angular velocity of link 2 relative to link 1";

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
  // the accelerations make the velocities states of their own: the joints' variables become
  // the dummies, so the FMU's states are named as in DIPC.CartDoublePendulum
  Real a(unit = "m/s2") "Cart acceleration";
  Real alpha1(unit = "rad/s2") "Angular acceleration of link 1";
  Real alpha2(unit = "rad/s2") "Angular acceleration of link 2 relative to link 1";
public

  World world "Inertial frame; the rail lies along its x axis";
  Prismatic rail "The cart's rail";
  PointMass cart(m = m1, g = g) "The cart";
  WorldForce push "The force F on the cart";
  // The links point along +z of their frame when up = +1 (the joint angles then turn clockwise
  // in the x-z plane) and along -z when up = -1 (counterclockwise).
  Revolute joint1(n = -up) "Joint of link 1 on the cart";
  Torque torque1(n = -up) "The torque T1 from the cart on link 1";
  FixedTranslation link1(final rx = 0, rz = up*l1) "Link 1";
  PointMass mass2(m = m2, g = g) "Mass m2 at the tip of link 1";
  Revolute joint2(n = -up) "Joint of link 2 on link 1";
  Torque torque2(n = -up) "The torque T2 from link 1 on link 2";
  FixedTranslation link2(final rx = 0, rz = up*l2) "Link 2";
  PointMass mass3(m = m3, g = g) "Mass m3 at the tip of link 2";
equation
  connect(world.frame, rail.frame_a);
  connect(rail.frame_b, cart.frame);
  connect(rail.frame_b, push.frame);
  connect(rail.frame_b, joint1.frame_a);
  connect(rail.frame_b, torque1.frame_a);
  connect(joint1.frame_b, torque1.frame_b);
  connect(joint1.frame_b, link1.frame_a);
  connect(link1.frame_b, mass2.frame);
  connect(link1.frame_b, joint2.frame_a);
  connect(link1.frame_b, torque2.frame_a);
  connect(joint2.frame_b, torque2.frame_b);
  connect(joint2.frame_b, link2.frame_a);
  connect(link2.frame_b, mass3.frame);

  push.fx = F;
  push.fz = 0;
  torque1.tau = T1;
  torque2.tau = T2;

  x = rail.s;
  theta1 = joint1.phi;
  theta2 = joint2.phi;
  v = der(x);
  omega1 = der(theta1);
  omega2 = der(theta2);
  a = der(v);
  alpha1 = der(omega1);
  alpha2 = der(omega2);

  xm1 = cart.x;
  zm1 = cart.z;
  xm2 = mass2.x;
  zm2 = mass2.z;
  xm3 = mass3.x;
  zm3 = mass3.z;
  kineticEnergy = cart.kineticEnergy + mass2.kineticEnergy + mass3.kineticEnergy;
  potentialEnergy = cart.potentialEnergy + mass2.potentialEnergy + mass3.potentialEnergy;
  totalEnergy = kineticEnergy + potentialEnergy;
end CartDoublePendulum;
