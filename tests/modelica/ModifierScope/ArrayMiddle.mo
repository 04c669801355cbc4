within ModifierScope;
model ArrayMiddle "One level down: passes its own g on in an array"
  parameter Real g = 2.0 "Reference speed, in m/s";
  Rates rates(v = {g, -g}) "Moves at {g, -g} of this model's g";
end ArrayMiddle;
