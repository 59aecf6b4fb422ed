"""Connection-code syntax: five digits per module, '-' within a chain, ';' between chains."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from modman.errors import CodeError, ModmanError
from modman.protocol import ModuleCode, format_chains, parse_chains


def test_paper_example_parses() -> None:
    (chain,) = parse_chains("00010-21114-00212-22214-00512-23112-00101")
    assert [c.module_id for c in chain] == ["000", "211", "002", "222", "005", "231", "001"]
    assert [c.branch for c in chain] == [1, 1, 1, 1, 1, 1, 0]
    assert [c.offset for c in chain] == [0, 4, 2, 4, 2, 2, 1]
    assert chain[1].phi == pytest.approx(3 * math.pi / 2)
    assert chain[6].phi == 0.0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty connection code"),
        ("0001", r"chain 1, module 1 \('0001'\): a module code is five digits, this one has 4"),
        ("00010-2111x", r"chain 1, module 2 \('2111x'\): .* characters other than digits 0-9"),
        ("00010--21114", r"chain 1, module 2 \(''\)"),
        ("00010-21114;", r"chain 2 is empty"),
        ("00010;;00010", r"chain 2 is empty"),
        ("000100", r"has 6 characters"),
    ],
)
def test_syntax_errors_name_the_place(text: str, message: str) -> None:
    with pytest.raises(CodeError, match=message):
        parse_chains(text)


@given(st.lists(st.lists(st.from_regex(r"\A[0-9]{5}\Z"), min_size=1, max_size=6), min_size=1, max_size=4))
def test_format_parse_round_trip(chains: list[list[str]]) -> None:
    text = ";".join("-".join(chain) for chain in chains)
    assert format_chains(parse_chains(text)) == text


@given(st.text(alphabet="0123456789-; x\n", max_size=40) | st.text(max_size=30))
def test_random_text_only_raises_modman_errors(text: str) -> None:
    try:
        parse_chains(text)
    except ModmanError as exc:
        assert "\n" not in str(exc).strip("\n") or "\n" in text


def test_module_code_str() -> None:
    assert str(ModuleCode("211", 1, 4)) == "21114"


def test_offset_digits_are_quarter_turns() -> None:
    """Our mapping (the paper gives none): d = 1..4 is (d - 1) x 90 degrees, d = 0 (a base) none."""
    from modman.protocol import OFFSET_DEGREES, offset_degrees, offset_digit

    assert OFFSET_DEGREES == (0, 90, 180, 270)
    for d in range(1, 5):
        assert offset_digit(offset_degrees(d)) == d
        assert ModuleCode("211", 1, d).phi == pytest.approx((d - 1) * math.pi / 2, abs=1e-15)
    assert ModuleCode("000", 1, 0).phi == 0.0
