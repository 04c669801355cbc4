within PackagingTests;
model Offset "A component with a parameter, made final by the model using it"
  parameter Real k = 1 "Offset";
end Offset;
