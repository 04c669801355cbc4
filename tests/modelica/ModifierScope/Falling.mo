within ModifierScope;
model Falling "A body speeding up at g from rest: v = g t"
  parameter Real g = 1.0 "Acceleration, in m/s2; the default the modifiers must override";
  Real v(start = 0, fixed = true) "Speed, in m/s";
equation
  der(v) = g;
end Falling;
