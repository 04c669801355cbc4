within ModifierScope;
model ArrayExtendedBase "extends Rates(v = {gOuter, 2*gOuter}): the array is taken in this class"
  parameter Real gOuter = 3.0 "Reference speed, in m/s";
  extends Rates(v = {gOuter, 2*gOuter});
end ArrayExtendedBase;
