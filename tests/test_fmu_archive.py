"""Unusable FMU files are refused with a specific error before anything is extracted or run."""
import re
from pathlib import Path

import pytest

from fmu.archive import FmuFileError, check_fmu, open_fmu
from fmu_edits import rewritten_fmu


@pytest.fixture
def good_fmu(plant_fmus) -> Path:
    return plant_fmus["inverted", 2]


def test_the_suites_fmu_opens(good_fmu, tmp_path):
    opened = open_fmu(good_fmu, tmp_path / "unzipped")
    assert opened.fmi_major == 2
    assert (tmp_path / "unzipped" / "binaries" / "linux64" / "InvertedDoublePendulum.so").is_file()


def test_not_a_zip(tmp_path):
    path = tmp_path / "plain.fmu"
    path.write_text("this is not an archive")
    with pytest.raises(FmuFileError, match=r"plain\.fmu: not a zip archive"):
        check_fmu(path)


def test_zip_slip_is_refused_and_nothing_is_written(good_fmu, tmp_path):
    evil = rewritten_fmu(good_fmu, tmp_path / "evil.fmu",
                   lambda name, data: [(name, data)] + ([("../../escaped.txt", b"x")] if name == "modelDescription.xml" else []))
    target = tmp_path / "deep" / "er" / "unzipped"
    with pytest.raises(FmuFileError, match=r"outside the extraction folder: \['\.\./\.\./escaped\.txt'\]"):
        open_fmu(evil, target)
    assert not (tmp_path / "deep" / "escaped.txt").exists() and not (tmp_path / "escaped.txt").exists()
    assert not target.exists()


def test_model_description_failing_the_schema(good_fmu, tmp_path):
    broken = rewritten_fmu(good_fmu, tmp_path / "schema.fmu", lambda name, data: [(
        name, data.replace(b'causality="parameter"', b'causality="sometimes"', 1) if name == "modelDescription.xml" else data)])
    with pytest.raises(FmuFileError, match=r"schema\.fmu: modelDescription\.xml fails the FMI schema: .*sometimes"):
        check_fmu(broken)


def test_missing_model_description(good_fmu, tmp_path):
    broken = rewritten_fmu(good_fmu, tmp_path / "nomd.fmu",
                     lambda name, data: [] if name == "modelDescription.xml" else [(name, data)])
    with pytest.raises(FmuFileError, match="no modelDescription.xml"):
        check_fmu(broken)


def test_no_binary_for_this_platform(good_fmu, tmp_path):
    windows_only = rewritten_fmu(good_fmu, tmp_path / "win.fmu", lambda name, data: [(
        name.replace("binaries/linux64/", "binaries/win64/").replace(".so", ".dll"), data)])
    with pytest.raises(FmuFileError, match=r"no binary for this platform: expected one of \['binaries/linux64/"):
        check_fmu(windows_only)


def test_unsupported_fmi_version(good_fmu, tmp_path):
    fmi1 = rewritten_fmu(good_fmu, tmp_path / "fmi1.fmu", lambda name, data: [(
        name, data.replace(b'fmiVersion="2.0"', b'fmiVersion="1.0"') if name == "modelDescription.xml" else data)])
    with pytest.raises(FmuFileError, match=r"fmi1\.fmu: FMI version '1\.0' is not supported \(2\.0 and 3\.0 are\)"):
        check_fmu(fmi1)


def test_malformed_xml(good_fmu, tmp_path):
    broken = rewritten_fmu(good_fmu, tmp_path / "xml.fmu", lambda name, data: [(
        name, data[: len(data) // 2] if name == "modelDescription.xml" else data)])
    with pytest.raises(FmuFileError, match=r"xml\.fmu: modelDescription\.xml is not well-formed XML: .*line"):
        check_fmu(broken)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such FMU file"):
        check_fmu(tmp_path / "absent.fmu")


def test_an_fmu_without_an_interface_to_run_is_refused_by_that_reason(good_fmu, tmp_path):
    """An FMI 3.0 FMU for Scheduled Execution only (the Reference FMUs' Clocks) has neither
    interface: said so, not "no binary ... expected one of []"."""
    def without_interfaces(name, data):
        if name != "modelDescription.xml":
            return [(name, data)]
        return [(name, re.sub(rb"<(CoSimulation|ModelExchange)\b[^>]*?(/>|>.*?</\1>)", b"", data, flags=re.DOTALL))]

    bare = rewritten_fmu(good_fmu, tmp_path / "bare.fmu", without_interfaces)
    with pytest.raises(FmuFileError, match=r"bare\.fmu: neither a Co-Simulation nor a Model Exchange interface"):
        check_fmu(bare)
