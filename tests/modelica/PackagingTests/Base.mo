within PackagingTests;
partial model Base "A partial base class with a parameter that Bounded fixes"
  parameter Real fixedByModification = 1 "Made final by Bounded";
end Base;
