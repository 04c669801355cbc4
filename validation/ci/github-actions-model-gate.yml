# Example GitHub Actions workflow for users of dipc-suite: build the FMUs from the Modelica
# source, validate them against the first-principles truth, and gate the merge on "the new FMU
# is still the same system" (equivalence with the committed golden record).
# Copy to .github/workflows/model-gate.yml in your repository.
name: model-gate

on:
  pull_request:
  push:
    branches: [main]

jobs:
  gate:
    runs-on: ubuntu-24.04
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Set up the suite (creates .venv from the pinned requirements)
        run: make .venv/.installed
      - name: Build the FMUs
        run: .venv/bin/dipc build --out build/fmus
      # --time-limit: an FMU that hangs fails the step with a message, not the job's timeout
      - name: Validate against the truth (exit 1 when an FMU check fails)
        run: .venv/bin/dipc --time-limit 900 validate --fmu build/fmus/fmi2/InvertedDoublePendulum.fmu --out out/validate
      - name: Gate on equivalence with the golden record (exit 1 when not equivalent, 2 for unusable input)
        run: >
          .venv/bin/dipc --time-limit 900 equiv validation/golden/InvertedDoublePendulum
          build/fmus/fmi2/InvertedDoublePendulum.fmu --junit out/equiv/junit.xml
      - name: Report
        if: always()
        run: .venv/bin/dipc report out/validate
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: model-gate
          path: |
            out/validate/report.html
            out/validate/report.pdf
            out/validate/junit.xml
            out/equiv/junit.xml
