"""The pipeline: a streamed evaluation gives the in-memory summary, wherever the chunks are cut."""

from __future__ import annotations

import dataclasses
import math

import pytest

from gcode_stiffness.evaluate import Placement
from gcode_stiffness.evaluate.pipeline import add_chunk, analyse_program, reader_options, stream_evaluations
from gcode_stiffness.evaluate.results import SummaryAccumulator
from tests.conftest import SAMPLES

CASE = SAMPLES / "case-study" / "planar-path.nc"


def assert_same_summary(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, float):
            assert (math.isnan(x) and math.isnan(y)) or x == pytest.approx(y, rel=1e-9), f.name
        elif f.name == "weakest_lines":
            assert [ln for ln, _ in x] == [ln for ln, _ in y]
            assert [k for _, k in x] == pytest.approx([k for _, k in y], rel=1e-12)
        else:
            assert x == y, f.name


@pytest.mark.parametrize("chunk_moves", [1, 2, 3, 7, 1000])
@pytest.mark.parametrize("placement", [Placement(0, 0, 700), Placement(250, 0, 1700)], ids=["reachable", "violating"])
def test_streamed_summary_equals_in_memory(ingersoll, chunk_moves, placement):
    options = reader_options(ingersoll)
    builder = SummaryAccumulator()
    for offset, ev in stream_evaluations(CASE, ingersoll, options, placement=placement, chunk_moves=chunk_moves):
        add_chunk(builder, ev, offset)
    whole = analyse_program(CASE, ingersoll, options, placement=placement).evaluation.summary
    assert_same_summary(builder.result(), whole)
    if placement.z == 1700:
        assert whole.violations  # the case that exercises runs crossing chunk boundaries


def test_dwell_at_a_chunk_start_keeps_the_cut_direction(ingersoll, tmp_path):
    program = tmp_path / "dwell.nc"
    program.write_text("G21 G90\nG0 X0 Y0 Z0\nG1 X40 F600\nG4 P0.5\nG1 Y30\n")
    options = reader_options(ingersoll)
    placement = Placement(0, 0, 800)
    whole = analyse_program(program, ingersoll, options, placement=placement).evaluation
    streamed = list(stream_evaluations(program, ingersoll, options, placement=placement, chunk_moves=1))
    dwell_whole = whole.load_dirs[whole.toolpath.motion == 4]
    dwell_chunk = [ev.load_dirs[ev.toolpath.motion == 4] for _, ev in streamed if (ev.toolpath.motion == 4).any()]
    assert dwell_chunk and (dwell_chunk[0] == dwell_whole).all()
    assert dwell_whole[0] == pytest.approx([1, 0, 0])


def test_reader_errors_in_the_stream_keep_their_own_message(tmp_path, ingersoll):
    """Only an interpolation with too many steps is the step error (naming the parameter and the program); a bad
    reader setting met while streaming stays the reader's error."""
    from gcode_stiffness.errors import ParameterError
    from gcode_stiffness.evaluate.pipeline import ReaderOptions

    program = tmp_path / "p.nc"
    program.write_text("G21 G90\nG0 X0 Y0 Z0\nG1 X10 F500\n")
    with pytest.raises(ParameterError, match="step_mm") as step:
        list(stream_evaluations(program, ingersoll, ReaderOptions(), step_mm=1e-300))
    assert step.value.subject == str(program)
    with pytest.raises(ValueError, match="rapid") as info:
        list(stream_evaluations(program, ingersoll, ReaderOptions(rapid_mm_per_min=-1.0)))
    assert not isinstance(info.value, ParameterError)


def test_reading_ahead_in_a_thread_gives_the_same_chunks(ingersoll, tmp_path):
    """``read_ahead``: the same evaluations in the same order; a bad line still ends the stream after the chunks
    before it, with the reader's error."""
    import numpy as np

    from gcode_stiffness.errors import NCProgramError

    options = reader_options(ingersoll)
    placement = Placement(250, 0, 1700)  # with violations
    plain = list(stream_evaluations(CASE, ingersoll, options, placement=placement, chunk_moves=3))
    ahead = list(stream_evaluations(CASE, ingersoll, options, placement=placement, chunk_moves=3, read_ahead=2))
    assert len(plain) == len(ahead) > 3
    for (o1, a), (o2, b) in zip(plain, ahead, strict=True):
        assert o1 == o2
        assert np.array_equal(a.k_load, b.k_load, equal_nan=True)
        assert np.array_equal(a.toolpath.poses, b.toolpath.poses)
        assert a.summary.violations == b.summary.violations
    program = tmp_path / "bad.nc"
    program.write_text("G21 G90\nG0 X0 Y0 Z0\n" + "G1 X10 F500\nG1 X0\n" * 20 + "G1 X5 Q7\n")
    seen = []
    with pytest.raises(NCProgramError, match="Q word") as info:
        for offset, ev in stream_evaluations(program, ingersoll, options, chunk_moves=4, read_ahead=2):
            seen.append(offset + len(ev.toolpath))
    assert info.value.line == 43
    assert seen and seen[-1] > 20  # the chunks before the bad line came first
