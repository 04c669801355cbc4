within DIPC.Components;
model World "The inertial frame at the origin, orientation 0"
  Frame frame "The inertial frame";
equation
  frame.x = 0;
  frame.z = 0;
  frame.phi = 0;
end World;
