within ModifierScope;
model Middle "One level down: passes its own g on"
  parameter Real g = 2.0 "Acceleration, in m/s2";
  Falling body(g = g) "Falls at this model's g";
end Middle;
