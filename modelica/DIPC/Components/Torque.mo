within DIPC.Components;
model Torque "Torque between two bodies about the axis of a revolute joint in the sense n: +tau on frame_b, -tau on frame_a"
  parameter Real n(unit = "1") = 1 "Sense of the torque: +1 counterclockwise, -1 clockwise";
  Frame frame_a "Frame of the body taking the reaction";
  Frame frame_b "Frame of the driven body";
  Real tau(unit = "N.m") "Torque on frame_b in the sense n";
equation
  frame_a.fx = 0;
  frame_a.fz = 0;
  frame_b.fx = 0;
  frame_b.fz = 0;
  frame_b.tau = -n*tau;
  frame_a.tau = n*tau;
end Torque;
