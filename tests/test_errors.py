"""The one-line renderings of our errors (DESIGN.md, errors.py)."""

from gcode_stiffness.errors import DataFileError, MachineSpecError, NCProgramError, UsageError


def test_nc_program_error_renders_file_line_column_reason_and_text():
    err = NCProgramError("part.nc", 123, 7, "G2 X10 Y5\n", "G2 needs I/J/K or R")
    assert str(err) == 'part.nc:123:7: G2 needs I/J/K or R: "G2 X10 Y5"'


def test_machine_spec_error_renders_key_path():
    err = MachineSpecError("m.toml", "struts.length_max_mm[3]", "must exceed length_min_mm")
    assert str(err) == "m.toml: struts.length_max_mm[3]: must exceed length_min_mm"


def test_data_file_error_and_usage_error():
    assert str(DataFileError("p.csv", 4, "column z: not a number: 'abc'")) == "p.csv:4: column z: not a number: 'abc'"
    assert str(UsageError("--at", "expected X,Y,Z")) == "--at: expected X,Y,Z"
