within PackagingTests;
model Decay "Exponential decay x' = -k x, local and package types: x(t) = x0 exp(-k t)"
  type Amount = Real(final unit = "mol", final quantity = "AmountOfSubstance", displayUnit = "mmol", min = 0,
    nominal = 2);
  parameter Rate k = 0.5 "Decay rate";
  output Amount x(start = 2, fixed = true) "Amount left";
equation
  der(x) = -rateScale*k*x;
  annotation(experiment(StopTime = 2, Tolerance = 1e-10),
    __OpenModelica_simulationFlags(lv = "LOG_STATS", s = "dassl"),
    __OpenModelica_commandLineOptions = "--matchingAlgorithm=PFPlusExt");
end Decay;
