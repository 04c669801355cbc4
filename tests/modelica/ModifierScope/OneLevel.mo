within ModifierScope;
model OneLevel "body.g = g is the enclosing g = 3, not body.g itself"
  parameter Real g = 3.0 "Acceleration, in m/s2";
  Falling body(g = g) "Falls at 3 m/s2";
  Falling doubled(g = 2*g) "Falls at 6 m/s2";
  output Real v = body.v "Speed of body, in m/s";
  output Real vDoubled = doubled.v "Speed of doubled, in m/s";
end OneLevel;
