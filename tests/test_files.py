"""Atomic writes: an interrupted write (Ctrl-C) leaves the previous file whole and no debris."""
import hashlib
import os

import pandas as pd
import pytest

from cosim.master import write_result
from fmu.files import sha256_of, write_atomically


def interrupt_the_rename(monkeypatch):
    def interrupted(source, target):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)


def test_interrupted_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "results.json"
    write_atomically(target, '{"old": true}')
    interrupt_the_rename(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        write_atomically(target, '{"new": true, "half": ')
    assert target.read_text() == '{"old": true}'
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_interrupted_co_simulation_result_is_not_half_written(tmp_path, monkeypatch, suffix):
    target = tmp_path / f"run{suffix}"
    interrupt_the_rename(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        write_result(pd.DataFrame({"time": [0.0, 0.1], "plant.x": [0.0, 1.0]}), target)
    assert list(tmp_path.iterdir()) == []


def test_written_file_reads_back_with_its_hash(tmp_path):
    payload = bytes(range(256)) * 5000
    path = write_atomically(tmp_path / "blob.bin", payload)
    assert path.read_bytes() == payload
    assert sha256_of(path) == hashlib.sha256(payload).hexdigest()
    assert oct(path.stat().st_mode & 0o777) == "0o644"
