within PackagingTests;
model Bounded "final parameters, a final modification and a constant: only p is settable"
  extends Base(final fixedByModification = 3);
  final parameter Real fixedByDeclaration = 2 "Final parameter";
  constant Real c = 4 "A constant";
  parameter Real p(min = -1, max = 1) = 0.5 "A bounded parameter";
  output Real y "Sum";
equation
  y = p + fixedByDeclaration + fixedByModification + c;
end Bounded;
