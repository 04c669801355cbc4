within PackagingTests;
model Bounded "final parameters, final modifications and a constant: only p is settable"
  extends Base(final fixedByModification = 3);
  Offset offset(final k = 6) "A component whose parameter is made final";
  final parameter Real fixedByDeclaration = 2 "Final parameter";
  constant Real c = 4 "A constant";
  parameter Real p(min = -1, max = 1) = 0.5 "A bounded parameter";
  output Real y "Sum";
equation
  y = p + fixedByDeclaration + fixedByModification + c + offset.k;
end Bounded;
