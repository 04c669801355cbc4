# dipc-suite: `make demo` and `make test` each set up .venv themselves on a fresh clone.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: demo test bench build clean system-deps msl compliance

# Debian packages: headless Chromium and poppler (pdftoppm, pdftotext) for the report tests,
# Pango and a font for WeasyPrint's PDF, and HarfBuzz's subsetter (WeasyPrint subsets the PDF's
# fonts with it in a tenth of fontTools' time: 0.14 s against 1.4 s for the demo's report).
SYSTEM_TOOLS := chromium pdftoppm pdftotext
SYSTEM_PACKAGES := chromium poppler-utils libpango-1.0-0 libpangoft2-1.0-0 libharfbuzz-subset0 fonts-dejavu-core
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

$(STAMP): requirements.txt pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip==24.3.1
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-build-isolation --no-deps -e .
	touch $(STAMP)

build: $(STAMP)
	$(BIN)/dipc build --out build/fmus

system-deps:
	@missing=""; for tool in $(SYSTEM_TOOLS); do command -v $$tool >/dev/null || missing=yes; done; \
	ldconfig -p | grep -q libpangoft2-1.0 || missing=yes; \
	ldconfig -p | grep -q libharfbuzz-subset || missing=yes; \
	if [ -n "$$missing" ]; then \
	  $(SUDO) apt-get update -qq && $(SUDO) DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(SYSTEM_PACKAGES); \
	fi

# The default campaign: audit, both configurations against the truth, every controller; it
# ends by writing the report (HTML, PDF, JUnit, summary) and prints the paths.
demo: build system-deps
	$(BIN)/dipc campaign validation/campaigns/default.toml --out $(OUT)/demo

test: $(STAMP) system-deps
	$(BIN)/python -m pytest -q

# Each stage owns its benchmark module; figures are written as JSON and text under $(OUT)/bench.
BENCH_MODULES := fmu.bench cosim.bench cosim.native_bench validation.bench reports.bench reports.report_bench reports.equivalence_bench

# The front end against two suites nobody here wrote (issue 24): the MSL examples against their
# reference results (out/bench/msl.txt) and the compliance suite, each test built alone
# (out/bench/compliance.json, docs/compliance.md); the compliance run takes most of an hour on
# 2 cores, so both belong here, never to `make test`. Pass front-end switches through, e.g.
# LIBRARY_SUITE_OPTIONS="--build-option front_end=rumoca".
LIBRARY_SUITE_OPTIONS ?=
msl: $(STAMP)
	mkdir -p $(OUT)/bench
	$(BIN)/python -m validation.library_suites.msl --out $(OUT)/bench $(LIBRARY_SUITE_OPTIONS)

compliance: $(STAMP)
	mkdir -p $(OUT)/bench
	$(BIN)/python -m validation.library_suites.compliance --out $(OUT)/bench $(LIBRARY_SUITE_OPTIONS)

bench: build msl compliance
	mkdir -p $(OUT)/bench
	for module in $(BENCH_MODULES); do $(BIN)/python -m $$module --out $(OUT)/bench || exit 1; done

clean:
	rm -rf build $(OUT)
