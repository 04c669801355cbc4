within DIPC.Controllers;
partial block StateFeedback "Cart force F = -K (s - s_ref) from the measured state and the set-point"
  parameter Real K_x(unit = "N/m") = 0 "Feedback gain on the cart position x (set by the design)";
  parameter Real K_theta1(unit = "N/rad") = 0 "Feedback gain on theta1 (set by the design)";
  parameter Real K_theta2(unit = "N/rad") = 0 "Feedback gain on theta2 (set by the design)";
  parameter Real K_v(unit = "N.s/m") = 0 "Feedback gain on the cart velocity v (set by the design)";
  parameter Real K_omega1(unit = "N.s/rad") = 0 "Feedback gain on omega1 (set by the design)";
  parameter Real K_omega2(unit = "N.s/rad") = 0 "Feedback gain on omega2 (set by the design)";
  input Real x(unit = "m") "Measured cart position";
  input Real theta1(unit = "rad") "Measured angle of link 1";
  input Real theta2(unit = "rad") "Measured angle of link 2 relative to link 1";
  input Real v(unit = "m/s") "Measured cart velocity";
  input Real omega1(unit = "rad/s") "Measured angular velocity of link 1";
  input Real omega2(unit = "rad/s") "Measured angular velocity of link 2";
  input Real x_ref(unit = "m") "Cart set-point";
  output Real F(unit = "N") "Cart force";
equation
  F = -(K_x*(x - x_ref) + K_theta1*theta1 + K_theta2*theta2 + K_v*v + K_omega1*omega1 + K_omega2*omega2);
end StateFeedback;
