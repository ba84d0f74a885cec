"""The fifth outsiders' pass on the command line and the simulation's runs: each case here
failed before its fix (an empty list item skipped, a frame with no depth refused without a
hint, a Ray address that hung, workers outliving a killed sweep, an output file truncated by
a refused command) and is now one line, exit 2, or the behaviour a user expects."""

from __future__ import annotations

import pytest

from backstroke.bodies import parse_anny_spec
from backstroke.cli import main
from backstroke.errors import InputError
from backstroke.population.sweep import methods_arg, speeds_arg


def _refused(capsys: pytest.CaptureFixture[str], argv: list[str], match: str) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1 and "error: " in lines[0], err
    assert match in lines[0], lines[0]
    return lines[0]


# --- 1. an empty item in a comma list ------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "position"),
    [("gender=1,,age=0.8", "item 2 of 3"), ("gender=1,", "item 2 of 2"), (",age=0.9", "item 1")],
)
def test_anny_spec_empty_item_refused(text: str, position: str) -> None:
    with pytest.raises(InputError, match=f"{position} of|{position} is empty"):
        parse_anny_spec(text)


def test_anny_spec_empty_is_every_default() -> None:
    assert parse_anny_spec("") == parse_anny_spec("age=0.8")


def test_empty_list_items_refused_on_the_cli(capsys: pytest.CaptureFixture[str]) -> None:
    _refused(capsys, ["demo", "--body", "anny:a,,b"], "item 2 of 3 is empty")
    _refused(
        capsys,
        ["population", "--bodies", "1", "--methods", "surface,,cubic", "--out", "unused"],
        "--methods 'surface,,cubic': item 2 of 3 is empty",
    )
    with pytest.raises(InputError, match="--speeds"):
        speeds_arg("slow,")
    assert methods_arg("surface, cubic") == ("surface", "cubic")
