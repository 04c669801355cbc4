"""The Modelica Association's compliance suite as a test of the front end.

Every test class of ModelicaCompliance carries ``__ModelicaAssociation(TestCase(shouldPass =
true|false))``. Each is built on its own (one ``build_models`` call in a child process with a
time limit: a crash or a hang is that test's result) and, once built, run to its StopTime in FMI 2
and 3. A shouldPass test passes when it builds and both runs reach StopTime with every assert
holding; a shouldFail test is refused when the build fails or a run fails at initialisation
(before its first communication step). Results go by the suite's folders (Classes, Equations,
Functions, ...) to ``docs/compliance.md`` and ``out/bench/compliance.json``.

Run: ``python -m validation.library_suites.compliance --out out/bench`` (``make compliance``).
"""
from __future__ import annotations

import argparse
import collections
import json
import re
import shutil
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

from . import libraries
from .building import build_isolated, host_folder
from .isolation import Failure, failure_of, run_isolated
from .msl import front_end_description, parse_build_options
from .simulation import simulate_to_stop_time

#: The issue's targets (issue 24, item 4), as fractions.
TARGET_SHOULD_PASS = 0.60
TARGET_SHOULD_FAIL = 0.80
#: Per test: a build and each run are stopped after this; a compliance test is a handful of
#: equations, which a working front end builds in seconds (gcc included).
BUILD_TIME_LIMIT_S = 180.0
SIMULATION_TIME_LIMIT_S = 60.0
WORK_DIR = libraries.REPO / "build" / "library-suites" / "compliance"
DOC_PATH = libraries.REPO / "docs" / "compliance.md"

# Source scanning: strings and comments are blanked first (same length, so offsets and lines
# stay), quoted identifiers ('...', which may hold quotes) kept; then class headers and
# "end Name;" are matched; nothing else of Modelica is parsed.
_QUOTED_IDENTIFIER = r"'(?:[^'\\]|\\.)*'"
_STRING_OR_COMMENT = re.compile(r'(?P<quoted>' + _QUOTED_IDENTIFIER + r')|"(?:[^"\\]|\\.)*"|//[^\n]*|/\*.*?\*/', re.S)
_WITHIN = re.compile(r"^\s*within\s+([\w.]*)\s*;", re.M)
_CLASS_OR_END = re.compile(
    r"\b(?:(?:(?:(?:encapsulated|partial|final|redeclare|replaceable|expandable|impure|pure|operator)\s+)*)"
    r"(?P<kind>model|block|class|package|function|record|connector|type)\s+(?:extends\s+)?"
    r"(?P<name>\w+|" + _QUOTED_IDENTIFIER + r")(?P<short>\s*=)?"
    r"|end\s+(?P<end>\w+|" + _QUOTED_IDENTIFIER + r")\s*;)")
_TEST_CASE = re.compile(r"__ModelicaAssociation\s*\(\s*TestCase\s*\(\s*shouldPass\s*=\s*(?P<flag>true|false)")
_NOT_CLASS_ENDS = {"if", "for", "when", "while"}
#: Classes annotated as a TestCase that are not tests: the suite's template for writing one.
NOT_TESTS = {"ModelicaCompliance.Template"}


@dataclass(frozen=True)
class ComplianceTest:
    """One test class: its full name, expectation, category (the suite's first-level folder)
    and where its TestCase annotation is."""

    name: str
    should_pass: bool
    category: str
    file: str
    line: int


def _blank(match: re.Match) -> str:
    """A string or comment replaced by spaces, its newlines kept; a quoted identifier as it is."""
    return match.group() if match["quoted"] else re.sub(r"[^\n]", " ", match.group())


def find_test_cases(path: Path) -> list[tuple[str, bool, int]]:
    """The ``(full class name, shouldPass, line)`` of every TestCase annotation in one file: the
    class is the innermost one open where the annotation stands."""
    source = path.read_text(encoding="utf-8-sig")  # some suite files start with a byte order mark
    code = _STRING_OR_COMMENT.sub(_blank, source)
    within = _WITHIN.search(code)
    prefix = [within[1]] if within and within[1] else []
    annotations = [(m.start(), m["flag"] == "true") for m in _TEST_CASE.finditer(code)]
    found, open_classes = [], []
    events = sorted([(m.start(), "class", m) for m in _CLASS_OR_END.finditer(code)] +
                    [(position, "test", flag) for position, flag in annotations], key=lambda event: event[0])
    for position, what, payload in events:
        if what == "test":
            if open_classes:
                found.append((".".join(prefix + open_classes), payload, code.count("\n", 0, position) + 1))
        elif payload["end"]:
            if payload["end"] not in _NOT_CLASS_ENDS and open_classes and open_classes[-1] == payload["end"]:
                open_classes.pop()
        elif not payload["short"]:
            open_classes.append(payload["name"])
    return found


def discover_tests(suite_folder: Path) -> list[ComplianceTest]:
    """Every test class below ``suite_folder`` (the folder holding ``ModelicaCompliance/``), by name."""
    suite_folder = Path(suite_folder)
    tests = []
    for path in sorted(suite_folder.rglob("*.mo")):
        for name, should_pass, line in find_test_cases(path):
            if name in NOT_TESTS:
                continue
            parts = name.split(".")
            tests.append(ComplianceTest(name, should_pass, parts[1] if len(parts) > 2 else "(top level)",
                                        str(path.relative_to(suite_folder)), line))
    return sorted(tests, key=lambda test: test.name)


@dataclass(frozen=True)
class ComplianceResult:
    """How one test went: ``stage`` is where it stopped ("build", "initialisation",
    "simulation") or "completed"; ``met`` whether that is what the test expects."""

    test: ComplianceTest
    stage: str
    met: bool
    failure: Failure | None
    seconds: float


def expectation_met(should_pass: bool, stage: str) -> bool:
    """A shouldPass test must complete; a shouldFail test must stop at build or initialisation.
    An "unresolved" test (the front end did not find it by name) meets neither."""
    return stage == "completed" if should_pass else stage in ("build", "initialisation")


#: How a test reaches ``build_models``: "own-folder" (the default: the test's file, the package.mo
#: of each folder above it and the suite's Icons.mo and Util.mo copied into a folder of its own,
#: given as the build's own Modelica) or "library" (the suite given as a library, the test named
#: in it: what a user of ``dipc build --library`` does). A front end that refuses a whole library
#: for one file it cannot parse (36 of the suite's files are beyond some parsers; the rumoca
#: front end of 22 Dec 2026 does) refuses every test in the library layout, and would count each
#: shouldFail test as refused for a reason not its own; the own-folder layout keeps such a file to
#: its own test, and suits a front end that builds only its own folder's models (pymoca's finds
#: no model in a library). Its cost: a test that
#: names a class of another file outside its package chain fails there (one does:
#: Scoping.NameLookup.Global.NonPackageLikeClassLookup).
LAYOUTS = ("own-folder", "library")
#: The suite's files every test may use (its base classes and comparison functions).
SUITE_SUPPORT_FILES = ("package.mo", "Icons.mo", "Util.mo")


def copy_test_folder(test: ComplianceTest, suite_folder: Path, destination: Path) -> Path:
    """The "own-folder" layout of ``test`` in ``destination`` (see :data:`LAYOUTS`); returns it."""
    suite_folder, destination = Path(suite_folder), Path(destination)
    test_file = Path(test.file)
    package_root = Path(test_file.parts[0])
    wanted = [package_root / name for name in SUITE_SUPPORT_FILES]
    wanted += [folder / "package.mo" for folder in test_file.parents if folder != Path(".")]
    wanted.append(test_file)
    for relative in dict.fromkeys(wanted):
        source = suite_folder / relative
        if source.exists():
            (destination / relative).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, destination / relative)
    return destination


def run_test(test: ComplianceTest, suite_folder: Path, work_dir: Path, build_options: dict,
             build_time_limit_s: float = BUILD_TIME_LIMIT_S, simulation_time_limit_s: float = SIMULATION_TIME_LIMIT_S,
             layout: str = "own-folder", keep_fmus: bool = False) -> ComplianceResult:
    """Build ``test`` alone (``layout``: :data:`LAYOUTS`), run its FMUs to StopTime (FMI 2, then
    3) and judge it."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout {layout!r}: expected one of {', '.join(LAYOUTS)}")
    started = time.perf_counter()
    test_dir = Path(work_dir) / "tests" / test.name
    if layout == "library":
        modelica_folder, library_folders = host_folder(work_dir), [suite_folder]
    else:
        modelica_folder, library_folders = copy_test_folder(test, suite_folder, test_dir / "modelica"), []
    outcome, whole_failure = build_isolated(modelica_folder, test_dir / "fmus", [test.name], library_folders,
                                            build_options, build_time_limit_s)
    built = outcome.built.get(test.name, {})
    stage, failure = "completed", None
    if set(built) != {2, 3}:
        failure = outcome.failures.get(test.name) or whole_failure or failure_of(
            "IncompleteBuild", f"built FMI versions {sorted(built)} only; expected 2 and 3")
        # a test the front end does not find by its name was not refused for being invalid: kept apart
        unresolved = failure.error_type == "ModelNotFoundError" and repr(test.name) in failure.message
        stage = "unresolved" if unresolved else "build"
    else:
        for version in (2, 3):
            run = run_isolated(simulate_to_stop_time, (built[version], []), simulation_time_limit_s)
            if run.failure is not None:
                stage, failure = "simulation", run.failure
                break
            if not run.value.completed:
                stage = run.value.stage
                failure = failure_of("SimulationFailed", f"FMI {version}, {run.value.stage}: {run.value.message}")
                break
    if not keep_fmus:
        shutil.rmtree(test_dir, ignore_errors=True)
    if failure is not None:  # name files as the suite does, not by this machine's copy of it
        failure = failure.with_paths_relative_to([modelica_folder, suite_folder])
    return ComplianceResult(test, stage, expectation_met(test.should_pass, stage), failure,
                            time.perf_counter() - started)


def run_suite(tests: list[ComplianceTest], suite_folder: Path, work_dir: Path = WORK_DIR,
              build_options: dict | None = None, workers: int = 2, progress: Path | None = None,
              **limits) -> list[ComplianceResult]:
    """:func:`run_test` for every test, ``workers`` at a time; each result is appended to
    ``progress`` (JSON lines) as it comes, so an interrupted run still shows what it measured."""
    build_options = dict(build_options or {})
    host_folder(work_dir)  # written once here, not by two workers at a time
    if progress is not None:
        progress.parent.mkdir(parents=True, exist_ok=True)
        progress.write_text("")

    writing = threading.Lock()  # a row is several kB: two workers' rows must not interleave

    def one(test):
        result = run_test(test, suite_folder, work_dir, build_options, **limits)
        if progress is not None:
            with writing, progress.open("a") as stream:
                stream.write(json.dumps(result_as_dict(result)) + "\n")
        return result

    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(one, tests))


def result_as_dict(result: ComplianceResult) -> dict:
    """A :class:`ComplianceResult` as JSON-ready data."""
    return {**asdict(result.test), "stage": result.stage, "met": result.met,
            "failure": result.failure.as_dict() if result.failure else None, "seconds": round(result.seconds, 3)}


def result_from_dict(row: dict) -> ComplianceResult:
    """A result read back from :func:`result_as_dict` (its failure classified by today's rules)."""
    test = ComplianceTest(row["name"], row["should_pass"], row["category"], row["file"], row["line"])
    failure = Failure.from_dict(row["failure"]) if row["failure"] else None
    return ComplianceResult(test, row["stage"], expectation_met(test.should_pass, row["stage"]), failure,
                            row["seconds"])


def summarise(results: list[ComplianceResult]) -> dict:
    """Counts overall and by category: shouldPass passed, shouldFail refused, internal messages."""
    def counts(group: list[ComplianceResult]) -> dict:
        should_pass = [r for r in group if r.test.should_pass]
        should_fail = [r for r in group if not r.test.should_pass]
        return {"should_pass": len(should_pass), "passed": sum(r.met for r in should_pass),
                "should_fail": len(should_fail), "refused": sum(r.met for r in should_fail),
                "accepted_invalid": sum(not r.met and r.stage != "unresolved" for r in should_fail),
                "unresolved": sum(r.stage == "unresolved" for r in group),
                "internal_messages": sum(1 for r in group if r.failure is not None and r.failure.internal),
                "crashes": sum(1 for r in group if r.failure is not None and r.failure.kind == "crash"),
                "timeouts": sum(1 for r in group if r.failure is not None and r.failure.kind == "timeout"),
                "unlocated_refusals": sum(1 for r in group if r.failure is not None and r.stage == "build"
                                          and r.failure.location is None)}

    by_category = collections.defaultdict(list)
    for result in results:
        by_category[result.test.category].append(result)
    return {"total": counts(results), "categories": {name: counts(group) for name, group in sorted(by_category.items())}}


def _percent(part: int, whole: int) -> str:
    return f"{100 * part / whole:.1f} %" if whole else "-"


def most_frequent_reasons(results: list[ComplianceResult], count: int = 15) -> list[tuple[int, str]]:
    """The commonest failure messages of shouldPass tests, numbers and names blanked so that one
    missing feature counts once: ``[(tests, message pattern)]``."""
    patterns = collections.Counter()
    for result in results:
        if result.test.should_pass and result.failure is not None:
            first_line = result.failure.summary(width=140, subject=result.test.name)
            patterns[re.sub(r"'[^']*'|\"[^\"]*\"|\b\d+(\.\d+)?\b|/\S+", "…", first_line)] += 1
    return [(tests, pattern) for pattern, tests in patterns.most_common(count)]


def format_markdown(results: list[ComplianceResult], summary: dict, about: dict) -> str:
    """docs/compliance.md: the figures against the targets, the per-category table and the
    commonest reasons."""
    total = summary["total"]
    lines = [
        "# The compliance suite on dipc build",
        "",
        "Regenerated by `make compliance` (`python -m validation.library_suites.compliance`); do not edit by",
        f"hand. Suite: ModelicaCompliance {about['suite']}; front end: {about['front_end']}; build options:",
        f"{about['build_options'] or 'none'}; {about['date']}; {about['seconds']:.0f} s over {about['workers']} workers.",
        "",
        "Each test is built on its own; a shouldPass test passes when it builds and runs to StopTime in FMI 2",
        "and 3 with every assert holding; a shouldFail test is refused when its build fails or a run fails",
        "at initialisation (before the first communication step).",
        "",
        f"- shouldPass built, simulated, asserts held: **{total['passed']} of {total['should_pass']} "
        f"({_percent(total['passed'], total['should_pass'])})**, target ≥ {TARGET_SHOULD_PASS:.0%}",
        f"- shouldFail refused: **{total['refused']} of {total['should_fail']} "
        f"({_percent(total['refused'], total['should_fail'])})**, target ≥ {TARGET_SHOULD_FAIL:.0%}; "
        f"{total['accepted_invalid']} invalid models accepted",
        f"- messages that are a tool's internal: {total['internal_messages']} (target 0); crashes "
        f"{total['crashes']}, timeouts {total['timeouts']}; build refusals without a file:line: "
        f"{total['unlocated_refusals']}",
        f"- tests the front end did not find by name (failed, whatever they expect): {total['unresolved']}; "
        f"layout: {about['layout']}",
        "",
        "| category | shouldPass passed | % | shouldFail refused | % | internal messages |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, c in summary["categories"].items():
        lines.append(f"| {name} | {c['passed']} / {c['should_pass']} | {_percent(c['passed'], c['should_pass'])} | "
                     f"{c['refused']} / {c['should_fail']} | {_percent(c['refused'], c['should_fail'])} | "
                     f"{c['internal_messages']} |")
    lines += ["", "## Commonest reasons a shouldPass test fails", "",
              "Quoted names and numbers blanked (…), so one missing feature counts once.", "",
              "| tests | message |", "| ---: | --- |"]
    lines += [f"| {tests} | " + pattern.replace("|", "\\|") + " |" for tests, pattern in most_frequent_reasons(results)]
    return "\n".join(lines) + "\n"


def write_outputs(results: list[ComplianceResult], about: dict, out_dir: Path, doc_path: Path = DOC_PATH) -> tuple:
    """Write ``out_dir/compliance.json`` (figures and every test's row) and ``doc_path``."""
    summary = summarise(results)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "compliance.json"
    json_path.write_text(json.dumps({"about": about, "summary": summary,
                                     "tests": [result_as_dict(r) for r in results]}, indent=1))
    Path(doc_path).parent.mkdir(parents=True, exist_ok=True)
    Path(doc_path).write_text(format_markdown(results, summary, about))
    return json_path, Path(doc_path)


def main(argv: list[str] | None = None) -> int:
    """Command line: run the suite (or the tests whose names start with ``--only``) and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="folder for compliance.json")
    parser.add_argument("--doc", type=Path, default=DOC_PATH, help="the Markdown table to regenerate")
    parser.add_argument("--only", action="append", default=[], metavar="PREFIX",
                        help="only tests whose full name starts with PREFIX (e.g. ModelicaCompliance.Equations)")
    parser.add_argument("--build-option", action="append", default=[], metavar="KEY=VALUE",
                        help="keyword argument passed to build_models, e.g. front_end=rumoca")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--layout", choices=LAYOUTS, default="own-folder",
                        help="how a test reaches build_models (see LAYOUTS in this module)")
    parser.add_argument("--build-time-limit", type=float, default=BUILD_TIME_LIMIT_S, metavar="S")
    parser.add_argument("--simulation-time-limit", type=float, default=SIMULATION_TIME_LIMIT_S, metavar="S")
    parser.add_argument("--work", type=Path, default=WORK_DIR, help="folder for each test's FMUs")
    parser.add_argument("--report-from", type=Path, metavar="JSON",
                        help="build nothing: write the outputs from a stored compliance.json (its rows "
                             "classified again by today's rules)")
    args = parser.parse_args(argv)
    if args.report_from:
        stored = json.loads(args.report_from.read_text())
        results = [result_from_dict(row) for row in stored["tests"]]
        json_path, doc_path = write_outputs(results, stored["about"], args.out, args.doc)
        print(f"wrote {json_path} and {doc_path} from {args.report_from}")
        return 0
    suite_folder = libraries.compliance_folder()
    tests = [test for test in discover_tests(suite_folder)
             if not args.only or any(test.name.startswith(prefix) for prefix in args.only)]
    build_options = parse_build_options(args.build_option)
    started = time.perf_counter()
    results = run_suite(tests, suite_folder, args.work, build_options, args.workers,
                        progress=args.out / "compliance.partial.jsonl", build_time_limit_s=args.build_time_limit,
                        simulation_time_limit_s=args.simulation_time_limit, layout=args.layout)
    about = {"suite": libraries.COMPLIANCE_TARBALL.removesuffix(".tar.gz").split("-")[-1],
             "front_end": front_end_description(build_options), "build_options": build_options,
             "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
             "seconds": time.perf_counter() - started, "workers": args.workers, "layout": args.layout,
             "selection": args.only or "all", "tests": len(tests)}
    json_path, doc_path = write_outputs(results, about, args.out, args.doc)
    total = summarise(results)["total"]
    print(f"shouldPass passed {total['passed']}/{total['should_pass']}, shouldFail refused "
          f"{total['refused']}/{total['should_fail']}, internal messages {total['internal_messages']}")
    print(f"wrote {json_path} and {doc_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
