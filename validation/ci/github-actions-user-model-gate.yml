# Example GitHub Actions workflow for a model of your own (any Modelica package the suite's
# compiler builds, not the DIPC): build the FMU, compare it with the reference result set
# committed beside the model, and fail the job naming each signal that differs (exit 1; 2 for
# unusable input). Copy to .github/workflows/model-gate.yml and set the three variables below.
#
# Write (or, after an intended change, rewrite) the reference result set once and commit it:
#   dipc build --modelica models/Oscillator --out build/user-fmus
#   dipc reference build/user-fmus/fmi2/DampedOscillator.fmu --out references/DampedOscillator --force
#
# tests/test_ci_workflow.py runs these steps on a package of its own.
name: user-model-gate

on:
  pull_request:
  push:
    branches: [main]

jobs:
  gate:
    runs-on: ubuntu-24.04
    timeout-minutes: 30
    env:
      MODEL_PACKAGE: models/Oscillator            # folder of the Modelica package
      MODEL: DampedOscillator                     # model to build and compare
      REFERENCE: references/DampedOscillator      # its committed reference result set
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Set up the suite (creates .venv from the pinned requirements)
        run: make .venv/.installed
      - name: Build the FMU of the model
        run: .venv/bin/dipc build --modelica "$MODEL_PACKAGE" --model "$MODEL" --out build/user-fmus
      - name: Gate on equivalence with the committed reference (exit 1 names each differing signal)
        run: >
          .venv/bin/dipc --time-limit 900 equiv "$REFERENCE" "build/user-fmus/fmi2/$MODEL.fmu"
          --junit out/equiv/junit.xml --plots out/equiv/plots
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: user-model-gate
          path: out/equiv
