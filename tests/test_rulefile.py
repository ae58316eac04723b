"""Rule files: grammar, errors with path/line/column, canonical printing."""

from __future__ import annotations

import pytest
from conftest import CLYDE, systems
from hypothesis import given

from mrcps import RuleSyntaxError, format_rules, load_rules, parse_rules
from mrcps.rulefile import Token, TokenError, parse_raw


def test_clyde_example_is_the_papers_seven_productions() -> None:
    ps = load_rules(CLYDE)
    assert [str(p) for p in ps] == [
        "00*0* / 10001",
        "00011 / 10000",
        "10000 / 10001",
        "00010 / 10010",
        "10010 / 10011",
        "0011* / 10100",
        "10100 / 10011",
    ]
    assert ps.width == 5 and ps.externals == ("00***",)


def test_grammar_features() -> None:
    text = """
    # comment line
    width 6
    capacity 4
    policy strength
    external 00_****
    chase: 00_11**, ~10_0000 / 10_0100 priority=2 strength=0.25   # trailing comment
    01**** / 010000
    """
    ps = parse_rules(text)
    assert (ps.width, ps.capacity, ps.policy, ps.externals) == (6, 4, "strength", ("00****",))
    first, second = ps
    assert first.label == "chase" and [str(c) for c in first.conditions] == ["0011**", "~100000"]
    assert (first.action, first.priority, first.strength) == ("100100", 2, 0.25)
    assert second.label == "p2"


def test_labels_that_look_like_headers_are_labels() -> None:
    ps = parse_rules("width: 1 / 0\n")
    assert ps[0].label == "width"


@pytest.mark.parametrize(
    ("text", "line", "column", "fragment"),
    [
        ("00011 / 1000\n", 1, 9, "has 4 bits, expected 5"),
        ("00011 / 10000\n0001 / 10000\n", 2, 1, "has 4 bits, expected 5"),
        ("0x011 / 10000\n", 1, 2, "expected ',' or '/'"),
        ("00011 10000\n", 1, 7, "expected ',' or '/'"),
        ("00011 /\n", 1, 8, "expected an action"),
        ("0011* / 1*100\n", 1, 10, "pass-through"),
        ("1 / 0 priority=high\n", 1, 16, "priority must be an integer"),
        ("1 / 0 strength=-1\n", 1, 16, "finite number >= 0"),
        ("1 / 0 strength=nan\n", 1, 16, "finite number >= 0"),
        ("1 / 0 colour=red\n", 1, 7, "unknown attribute"),
        ("1 / 0 priority=1 priority=2\n", 1, 18, "given twice"),
        ("a: 1 / 0\na: 0 / 1\n", 2, 1, "already used on line 1"),
        ("1 / 0\nwidth 1\n", 2, 1, "before the first production"),
        ("width five\n", 1, 7, "positive integer"),
        ("width 5 6\n", 1, 9, "one value"),
        ("capacity 0\n1 / 0\n", 1, 10, "positive integer"),
        ("policy loud\n", 1, 8, "policy must be one of"),
        ("width 3\nexternal 0*\n", 2, 10, "has 2 bits, expected 3"),
        ("# nothing\n", 1, 1, "no productions: a production set has one or more"),
        ("~ / 1\n", 1, 3, "expected a condition"),
        ("__ / 1\n", 1, 1, "only '_' separators"),
    ],
)
def test_errors_name_line_column_and_expectation(text: str, line: int, column: int, fragment: str) -> None:
    with pytest.raises(RuleSyntaxError) as info:
        parse_rules(text, path="prog.prs")
    err = info.value
    assert (err.path, err.line, err.column) == ("prog.prs", line, column), str(err)
    assert fragment in err.reason
    assert str(err).startswith(f"prog.prs:{line}:{column}: ")


def test_passthrough_error_gives_the_papers_reason_and_the_transform() -> None:
    with pytest.raises(RuleSyntaxError) as info:
        parse_rules("01*11 / 11*10\n")
    assert "single-action" in info.value.reason and "expand_passthrough" in info.value.reason


def test_unreadable_file_is_a_rule_syntax_error(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(RuleSyntaxError, match="cannot read"):
        load_rules(tmp_path / "missing.prs")
    bad = tmp_path / "bin.prs"
    bad.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(RuleSyntaxError, match="NUL byte"):
        load_rules(bad)


@pytest.mark.parametrize(
    ("data", "line", "column", "fragment"),
    [
        (b"00011 / 10000\n10\xff00 / 10001\n", 2, 3, "not UTF-8: byte 0xff"),
        (b"00011 / 10000\n\n100\x0000 / 10001\n", 3, 4, "NUL byte"),
        (b"00011 / 10000\n00011 / 1\x0c0001\n", 2, 10, "control character"),
    ],
)
def test_binary_and_undecodable_files_are_refused_with_line_and_column(
    tmp_path, data: bytes, line: int, column: int, fragment: str
) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "bad.prs"
    bad.write_bytes(data)
    with pytest.raises(RuleSyntaxError, match=fragment) as info:
        load_rules(bad)
    assert (info.value.line, info.value.column) == (line, column)


def test_dev_zero_is_refused_at_once() -> None:
    with pytest.raises(RuleSyntaxError, match="not a regular file"):
        load_rules("/dev/zero")


def test_bom_and_crlf_are_read_as_plain_text(tmp_path) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "win.prs"
    f.write_bytes("\ufeffwidth 5\r\n# a comment\r\navoid: 00011 / 10000  # why\r\n10000 / 10001\r\n".encode())
    ps = load_rules(f)
    assert [p.label for p in ps] == ["avoid", "p2"]
    assert ps == parse_rules("width 5\navoid: 00011 / 10000\n10000 / 10001\n")


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("width \u00b2\n00011 / 10000\n", "width must be a positive integer, found '\u00b2'"),
        ("width " + "9" * 5000 + "\n00011 / 10000\n", "width of 5,000 digits is past the limit of 1,024"),
        ("width 100000000000000000000\n00011 / 10000\n", "past the limit of 1,024"),
        ("width 1000000000\n00011 / 10000\n", "width 1,000,000,000 is past the limit of 1,024"),
        ("capacity 10000000\n00011 / 10000\n", "capacity 10,000,000 is past the limit of 1,000,000"),
        ("0" * 2000 + " / " + "1" * 2000 + "\n", "width 2,000 is past the limit of 1,024"),
        ("00011 / 10000 strength\n", "strength needs a value: write strength=0.5"),
        ("00011 / 10000 priority\n", "priority needs a value"),
        ("00011 / 10000 priority=" + "9" * 5000 + "\n", "priority must be an integer of at most 18 digits"),
        ("00011 / 10000 strength=" + "9" * 5000 + "\n", "strength must be a finite number"),
        ("width 5\n", "no productions: a production set has one or more"),
        ("", "no productions"),
    ],
)
def test_bad_sizes_and_values_are_refused_with_a_short_message(text: str, fragment: str) -> None:
    with pytest.raises(RuleSyntaxError) as info:
        parse_rules(text, path="big.prs")
    assert fragment in str(info.value)
    assert len(str(info.value)) < 200


@pytest.mark.parametrize(
    "text",
    [
        "00011 / " + "1" * 100_000 + "\n",
        "00011 / 10000 " + "x" * 100_000 + "\n",
        "00011 / 10000 source=" + "-" * 100_000 + "\n",
        "00011 " + "0" * 100_000 + "\n",
        "width 5\n00011 / 10000 " + "strength=" + "1" * 100_000 + "\n",
        "policy " + "q" * 100_000 + "\n",
    ],
)
def test_errors_never_echo_a_long_token(text: str) -> None:
    with pytest.raises(RuleSyntaxError) as info:
        parse_rules(text)
    assert len(str(info.value)) < 300


@given(systems())
def test_parse_of_print_is_identity(case) -> None:  # type: ignore[no-untyped-def]
    ps, _ = case
    if not len(ps):  # an empty set is not a rule file (production_set ::= <production>+)
        with pytest.raises(RuleSyntaxError, match="no productions"):
            parse_rules(format_rules(ps))
        return
    assert parse_rules(format_rules(ps)) == ps


def test_print_is_canonical() -> None:
    ps = parse_rules("capacity 3\nx: 0_1, ~1* / 11 priority=-2 strength=0.5\n")
    assert format_rules(ps) == "width 2\ncapacity 3\nx: 01, ~1* / 11 priority=-2 strength=0.5\n"


def _names(line: str, pos: int, one_message: bool, width: int | None) -> Token | None:
    """A toy extension grammar: ``$NAME`` stands for a 3-bit message (not in actions)."""
    if not line.startswith("$", pos):
        return None
    end = pos + 1
    while end < len(line) and line[end].isalpha():
        end += 1
    if one_message:
        raise TokenError("no $names in actions", pos)
    return Token(line[pos:end], end, 3)


def test_the_core_parser_takes_a_token_hook_and_knows_no_grammar_of_its_own() -> None:
    raws, parsed = parse_raw("$seen, ~0*1 / 100\n", token=_names)
    assert raws[0].conditions == ("$seen", "~0*1") and raws[0].action == "100" and parsed.width == 3
    with pytest.raises(RuleSyntaxError, match="no \\$names in actions") as info:
        parse_raw("001 / $seen\n", path="x.prs", token=_names)
    assert (info.value.line, info.value.column) == (1, 7)
    # without a hook, the robot programs' references are not rule-file syntax
    with pytest.raises(RuleSyntaxError, match="expected a condition over"):
        parse_raw("@global:011 / 10000\n")


@given(systems())
def test_the_one_match_fast_path_reads_what_the_cursor_parser_reads(case) -> None:  # type: ignore[no-untyped-def]
    ps, _ = case
    if not len(ps):
        return
    text = format_rules(ps).replace(": ", ":   ", 1).replace(" / ", "/")
    slow = parse_raw(text, token=lambda line, pos, one, width: None)  # a hook turns the fast path off
    assert parse_raw(text) == slow and [r.written for r in parse_raw(text)[0]] == [r.written for r in slow[0]]
