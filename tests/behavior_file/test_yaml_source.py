"""Tests of the YAML loader: each kind of bad input is refused with an exact, located message."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from wbcspec.behavior_file.yaml_source import MAX_FILE_SIZE, MAX_NESTING_DEPTH, load_yaml_source
from wbcspec.errors import Diagnostic, SourceLocation, SpecError

BAD = Path(__file__).parent / "bad"
ROOT = Path(__file__).resolve().parent.parent.parent


def refusal(path: Path) -> SpecError:
    """Loads a file that must be refused and returns the error."""
    with pytest.raises(SpecError) as caught:
        load_yaml_source(path)
    return caught.value


def write(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --- files that cannot be read ------------------------------------------------------------


def test_missing_file_is_refused_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "nowhere.yaml"
    assert str(refusal(path)) == f"{path}: file not found"


def test_directory_is_refused_in_one_line(tmp_path: Path) -> None:
    assert str(refusal(tmp_path)) == f"{tmp_path}: is a directory, not a YAML file"


def test_too_large_file_is_refused_before_parsing(tmp_path: Path) -> None:
    path = tmp_path / "too_large.yaml"
    # Invalid YAML: had it been parsed, the error would be a syntax error instead.
    path.write_bytes(b"[" * (MAX_FILE_SIZE + 1))
    assert str(refusal(path)) == (
        f"{path}:1:{MAX_FILE_SIZE + 1}: file is too large ({MAX_FILE_SIZE + 1} bytes; the limit "
        f"is {MAX_FILE_SIZE} bytes, passed here)"
    )


def test_too_large_file_points_at_the_line_where_the_limit_falls(tmp_path: Path) -> None:
    path = tmp_path / "too_large.yaml"
    line = b"a" * 99 + b"\n"  # 100 bytes a line
    path.write_bytes(line * (MAX_FILE_SIZE // 100 + 1))
    limit_line, limit_column = divmod(MAX_FILE_SIZE, 100)
    assert str(refusal(path)).startswith(f"{path}:{limit_line + 1}:{limit_column + 1}: ")


def test_a_named_pipe_is_read_once(tmp_path: Path) -> None:
    """A FIFO yields its text to one reader only: reading it twice would hang."""
    import os
    import threading

    from wbcspec.behavior_file.compiler import compile_behavior

    fifo = tmp_path / "behavior.yaml"
    os.mkfifo(fifo)
    text = (ROOT / "behaviors" / "paper" / "elbow_oscillation.yaml").read_text()

    def feed() -> None:
        with open(fifo, "w") as stream:
            stream.write(text)

    compiled = []
    writer = threading.Thread(target=feed, daemon=True)
    reader = threading.Thread(target=lambda: compiled.append(compile_behavior(fifo)), daemon=True)
    writer.start()
    reader.start()
    # A second read would wait for a writer forever: the reader must be done well before this.
    reader.join(timeout=60)
    assert not reader.is_alive(), "compiling the FIFO hangs: the file is read twice"
    assert compiled[0].text == text


def test_file_at_the_size_limit_is_accepted(tmp_path: Path) -> None:
    padding = "#" * (MAX_FILE_SIZE - len("a: 1\n") - 1) + "\n"
    path = write(tmp_path, "a: 1\n" + padding)
    assert path.stat().st_size == MAX_FILE_SIZE
    assert load_yaml_source(path).data == {"a": 1}


def test_latin1_file_is_refused_with_position_and_byte_offset() -> None:
    path = BAD / "not_utf8.yaml"
    assert b"\xe9" in path.read_bytes()  # really latin-1: 'é' as a single byte
    assert str(refusal(path)) == (
        f"{path}:1:10: file is not valid UTF-8 (byte 0xe9 at byte offset 9); "
        "save it with UTF-8 encoding"
    )


def test_non_utf8_column_counts_characters_not_bytes(tmp_path: Path) -> None:
    path = tmp_path / "mixed.yaml"
    # 'é' is two bytes in UTF-8 but one column in an editor.
    path.write_bytes("a: 1\nnamé: ".encode() + b"\xff\n")
    error = refusal(path)
    assert error.diagnostics[0].location == SourceLocation(str(path), 2, 7)
    assert "byte 0xff at byte offset 12" in str(error)


# --- YAML that cannot be parsed -----------------------------------------------------------


def test_syntax_error_reports_pyyaml_position_and_problem() -> None:
    path = BAD / "syntax_error.yaml"
    assert str(refusal(path)) == (
        f"{path}:6:4: YAML syntax error: expected <block end>, but found '<block mapping start>' "
        "(while parsing a block collection at line 4, column 3)"
    )


def test_tab_indentation_is_a_syntax_error(tmp_path: Path) -> None:
    path = write(tmp_path, "name: x\nbehaviors:\n\t- a\n")
    message = str(refusal(path))
    assert message.startswith(f"{path}:3:1: YAML syntax error: found character '\\t'")
    assert "\n" not in message


def test_control_character_is_refused_with_position(tmp_path: Path) -> None:
    path = write(tmp_path, 'name: x\ndescription: "a\x07b"\n')
    assert str(refusal(path)) == (
        f"{path}:2:16: the file contains the control character U+0007, which YAML does not allow"
    )


def test_second_document_is_refused(tmp_path: Path) -> None:
    path = write(tmp_path, "name: a\n---\nname: b\n")
    assert str(refusal(path)) == (
        f"{path}:2:1: the file must hold a single YAML document, but another one starts here"
    )


def test_deep_nesting_is_refused_without_recursion_error(tmp_path: Path) -> None:
    path = write(tmp_path, "a: " + "[" * 100_000 + "]" * 100_000 + "\n")
    assert str(refusal(path)) == (
        f"{path}:1:{3 + MAX_NESTING_DEPTH}: the file is nested too deeply "
        f"(more than {MAX_NESTING_DEPTH} levels)"
    )


# --- documents without a mapping at the top -----------------------------------------------


def test_empty_file_is_refused() -> None:
    path = BAD / "empty.yaml"
    assert path.read_bytes() == b""
    message = f"{path}:1:1: the file is empty; expected a mapping such as 'name: ...'"
    assert str(refusal(path)) == message


@pytest.mark.parametrize("text", ["# only a comment\n", "---\n", "~\n", "\n\n"])
def test_file_without_content_is_empty(tmp_path: Path, text: str) -> None:
    path = write(tmp_path, text)
    assert "the file is empty" in str(refusal(path))


def test_root_list_is_refused() -> None:
    path = BAD / "root_list.yaml"
    assert str(refusal(path)) == (
        f"{path}:1:1: the top level of the file must be a mapping (key: value lines), not a list"
    )


def test_root_scalar_is_refused(tmp_path: Path) -> None:
    path = write(tmp_path, "just some words\n")
    assert str(refusal(path)) == (
        f"{path}:1:1: the top level of the file must be a mapping (key: value lines), not a string"
    )


# --- mappings -----------------------------------------------------------------------------


def test_duplicate_key_is_refused_naming_the_first() -> None:
    path = BAD / "duplicate_key.yaml"
    assert str(refusal(path)) == (
        f"{path}:10:5: behaviors.0.weight: duplicate key 'weight' (first defined at line 9, "
        "column 5)"
    )


def test_non_string_key_is_refused() -> None:
    path = BAD / "non_string_key.yaml"
    assert str(refusal(path)) == (
        f"{path}:5:5: initial.joints: mapping keys must be strings, but '1' is an integer "
        "(quote it to make it a string)"
    )


@pytest.mark.parametrize(
    ("key", "kind"),
    [("true", "a boolean"), ("1.5", "a number"), ("null", "null")],
)
def test_other_non_string_keys_are_refused(tmp_path: Path, key: str, kind: str) -> None:
    path = write(tmp_path, f"name: x\n{key}: 1\n")
    assert str(refusal(path)) == (
        f"{path}:2:1: mapping keys must be strings, but '{key}' is {kind} "
        "(quote it to make it a string)"
    )


def test_yaml11_words_are_string_keys(tmp_path: Path) -> None:
    # PyYAML would turn these keys into booleans (and then complain or collide).
    path = write(tmp_path, "on: 1\noff: 2\nyes: 3\nno: 4\n")
    assert load_yaml_source(path).data == {"on": 1, "off": 2, "yes": 3, "no": 4}


def test_merge_key_is_refused() -> None:
    path = BAD / "merge_key.yaml"
    assert str(refusal(path)) == (
        f"{path}:4:5: behaviors.0: YAML merge keys ('<<') are not supported; "
        "write the entries out in full"
    )


# --- aliases and tags ---------------------------------------------------------------------


def test_alias_bomb_is_refused_quickly_without_expansion() -> None:
    path = BAD / "alias_bomb.yaml"
    started = time.perf_counter()
    error = refusal(path)
    elapsed = time.perf_counter() - started
    lines = str(error).splitlines()
    assert lines[0] == (
        f"{path}:3:8: b.0: YAML aliases are not supported (found '*a'); write the value out in full"
    )
    assert len(lines) == 80  # every alias is reported: 8 lines of 10
    assert all("YAML aliases are not supported" in line for line in lines)
    assert elapsed < 5.0  # expanded, it would be 10^9 strings


def test_single_alias_is_refused(tmp_path: Path) -> None:
    path = write(tmp_path, "point: &origin [0, 0, 0]\nother: *origin\n")
    assert str(refusal(path)) == (
        f"{path}:2:8: other: YAML aliases are not supported (found '*origin'); "
        "write the value out in full"
    )


def test_anchor_without_alias_is_harmless(tmp_path: Path) -> None:
    path = write(tmp_path, "point: &origin [0, 0, 0]\n")
    assert load_yaml_source(path).data == {"point": [0, 0, 0]}


def test_python_tag_is_refused_and_not_executed() -> None:
    path = BAD / "unsupported_tag.yaml"
    assert str(refusal(path)) == (
        f"{path}:2:11: duration: unsupported YAML tag '!!python/object/apply:os.system'"
    )


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("!!int abc", "'abc' is not a valid !!int"),
        ("!!bool yes", "'yes' is not a valid !!bool"),
        ("!!binary aGk=", "unsupported YAML tag '!!binary'"),
        ("!custom 3", "unsupported YAML tag '!custom'"),
        ("!!set {a}", "unsupported YAML tag '!!set'"),
    ],
)
def test_unsupported_or_invalid_tags_are_refused(tmp_path: Path, value: str, message: str) -> None:
    path = write(tmp_path, f"value: {value}\n")
    assert str(refusal(path)) == f"{path}:1:8: value: {message}"


def test_explicit_core_tags_are_accepted(tmp_path: Path) -> None:
    path = write(tmp_path, "a: !!str 12\nb: !!float 3\nc: !!int '7'\n")
    assert load_yaml_source(path).data == {"a": "12", "b": 3.0, "c": 7}


def test_all_problems_are_reported_at_once_in_file_order(tmp_path: Path) -> None:
    path = write(tmp_path, "a: 1\nb: &x [1]\nc: *x\na: 2\nd: !!binary aGk=\n")
    assert str(refusal(path)).splitlines() == [
        f"{path}:3:4: c: YAML aliases are not supported (found '*x'); write the value out in full",
        f"{path}:4:1: a: duplicate key 'a' (first defined at line 1, column 1)",
        f"{path}:5:4: d: unsupported YAML tag '!!binary'",
    ]


# --- scalars: the YAML 1.2 core schema ----------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1e3", 1000.0),
        ("1.5e-3", 0.0015),
        ("-2E+2", -200.0),
        ("+.5", 0.5),
        ("3.", 3.0),
        ("12", 12),
        ("-7", -7),
        ("010", 10),  # decimal in YAML 1.2, octal 8 in YAML 1.1
        ("0o17", 15),
        ("0x1F", 31),
        ("on", "on"),
        ("off", "off"),
        ("yes", "yes"),
        ("No", "No"),
        ("true", True),
        ("False", False),
        ("TRUE", True),
        ("~", None),
        ("null", None),
        ("", None),
        ("1_000", "1_000"),
        ("2024-01-01", "2024-01-01"),  # no implicit dates
        ("'1e3'", "1e3"),
        ('"true"', "true"),
        (".inf", math.inf),
        ("-.Inf", -math.inf),
    ],
)
def test_scalars_follow_yaml_1_2(tmp_path: Path, text: str, expected: object) -> None:
    value = load_yaml_source(write(tmp_path, f"value: {text}\n")).data["value"]
    assert value == expected
    assert type(value) is type(expected)


def test_nan_is_a_float(tmp_path: Path) -> None:
    value = load_yaml_source(write(tmp_path, "value: .nan\n")).data["value"]
    assert isinstance(value, float)
    assert math.isnan(value)


def test_huge_integer_is_refused(tmp_path: Path) -> None:
    path = write(tmp_path, "value: " + "9" * 5000 + "\n")
    assert str(refusal(path)) == f"{path}:1:8: value: integer is too large"


# --- locations ----------------------------------------------------------------------------


LOCATED = """\
name: demo
behaviors:
  - name: reach
    gains:
      stiffness: 10
    target: {value: [1, 2, 3]}
"""


def test_location_points_at_values(tmp_path: Path) -> None:
    path = write(tmp_path, LOCATED)
    document = load_yaml_source(path)
    file = str(path)
    assert document.location(()) == SourceLocation(file, 1, 1)
    assert document.location(("name",)) == SourceLocation(file, 1, 7)
    assert document.location(("behaviors", 0)) == SourceLocation(file, 3, 5)
    assert document.location(("behaviors", 0, "gains")) == SourceLocation(file, 5, 7)
    assert document.location(("behaviors", 0, "gains", "stiffness")) == SourceLocation(file, 5, 18)
    assert document.location(("behaviors", 0, "target", "value", 2)) == SourceLocation(file, 6, 28)


def test_location_of_key_on_request(tmp_path: Path) -> None:
    path = write(tmp_path, LOCATED)
    document = load_yaml_source(path)
    location = document.location(("behaviors", 0, "gains", "stiffness"), prefer_key=True)
    assert location == SourceLocation(str(path), 5, 7)


def test_missing_path_falls_back_to_nearest_parent(tmp_path: Path) -> None:
    path = write(tmp_path, LOCATED)
    document = load_yaml_source(path)
    assert document.location(("behaviors", 0, "frame")) == SourceLocation(str(path), 3, 5)
    # The sequence under 'behaviors' starts at its first '-'.
    assert document.location(("behaviors", 5, "frame")) == SourceLocation(str(path), 3, 3)
    assert document.location(("nothing", "here")) == SourceLocation(str(path), 1, 1)
    assert not document.has(("behaviors", 0, "frame"))
    assert document.has(("behaviors", 0, "name"))


def test_byte_order_mark_does_not_shift_columns(tmp_path: Path) -> None:
    path = write(tmp_path, "\ufeffname: demo\n")
    document = load_yaml_source(path)
    assert document.data == {"name": "demo"}
    assert document.location(("name",)) == SourceLocation(str(path), 1, 7)


def test_data_is_plain_python(tmp_path: Path) -> None:
    document = load_yaml_source(write(tmp_path, LOCATED))
    assert document.data == {
        "name": "demo",
        "behaviors": [
            {"name": "reach", "gains": {"stiffness": 10}, "target": {"value": [1, 2, 3]}}
        ],
    }
    assert document.file == str(document.path)


# --- diagnostics --------------------------------------------------------------------------


def test_diagnostic_formats() -> None:
    location = SourceLocation("spec.yaml", 3, 5)
    assert str(location) == "spec.yaml:3:5"
    assert str(Diagnostic(location, "behaviors.0.weight", "must be >= 0")) == (
        "spec.yaml:3:5: behaviors.0.weight: must be >= 0"
    )
    assert Diagnostic(None, "robot", "no such robot").format("spec.yaml") == (
        "spec.yaml: robot: no such robot"
    )
    assert str(Diagnostic(location, "", "file is empty")) == "spec.yaml:3:5: file is empty"
    assert str(Diagnostic(location, "rate", "is slow", "warning")) == (
        "spec.yaml:3:5: rate: warning: is slow"
    )


def test_diagnostic_stays_on_one_line() -> None:
    diagnostic = Diagnostic(SourceLocation("f", 1, 1), "a\nb", "bad\nvalue")
    assert str(diagnostic) == "f:1:1: a\\nb: bad\\nvalue"


def test_spec_error_joins_lines_and_names_the_file() -> None:
    error = SpecError(
        "spec.yaml",
        [
            Diagnostic(SourceLocation("spec.yaml", 1, 1), "name", "first"),
            Diagnostic(None, "base", "second"),
            Diagnostic(SourceLocation("spec.yaml", 4, 2), "rate", "third", "warning"),
        ],
    )
    assert str(error) == (
        "spec.yaml:1:1: name: first\nspec.yaml: base: second\nspec.yaml:4:2: rate: warning: third"
    )
    assert [diagnostic.message for diagnostic in error.errors] == ["first", "second"]
    assert [diagnostic.message for diagnostic in error.warnings] == ["third"]
