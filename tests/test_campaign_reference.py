"""docs/campaign-file.md documents every key the campaign parser accepts, and only those: the
keys are asked of the parser (an unknown key's message lists the known ones), the committed
file is the generated one."""
from __future__ import annotations

import pytest

from reports.cli import build_parser
from validation import campaign_reference
from validation.campaign_reference import REFERENCE_FILE, TABLES, accepted_keys, render


@pytest.mark.parametrize("table", TABLES)
def test_every_key_the_parser_accepts_is_documented_and_no_other(table):
    accepted = accepted_keys(table)
    assert accepted, f"the parser accepts no key in {table}?"
    assert set(accepted) == set(TABLES[table][1])


def test_the_parser_is_asked_not_a_copy_of_its_lists(monkeypatch):
    """A key the parser starts to accept shows up in the probe (and so fails the test above)."""
    from validation.campaign import expansion

    monkeypatch.setattr(expansion, "CAMPAIGN_KEYS", (*expansion.CAMPAIGN_KEYS, "new_setting"))
    assert "new_setting" in accepted_keys("[campaign]")
    with pytest.raises(KeyError, match="new_setting"):
        render()


def test_the_committed_reference_is_the_generated_one():
    assert REFERENCE_FILE.read_text() == render(), (
        f"{REFERENCE_FILE} is stale: run `python -m {campaign_reference.__name__}`")


def test_dipc_campaign_help_points_to_the_reference():
    subparsers = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    help_text = subparsers.choices["campaign"].format_help()
    assert "docs/campaign-file.md" in help_text.replace("\n", " ").replace("  ", " ")
    assert REFERENCE_FILE.relative_to(REFERENCE_FILE.parents[1]).as_posix() == "docs/campaign-file.md"
