within ModifierScope;
model Extended "extends Falling(g = gOuter): the modifier is taken in this class"
  parameter Real gOuter = 3.0 "Acceleration, in m/s2";
  extends Falling(g = gOuter);
  output Real speed = v "Speed, in m/s";
end Extended;
