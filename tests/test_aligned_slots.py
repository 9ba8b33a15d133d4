"""The arrays the pair loops load vectors from start on a cache line (simd.aligned), so that no
vector of LANES doubles at a multiple of LANES straddles two lines: the fluid and wall slots, the
packed entries' kernel values, the pair viscosity and the implicit operator's coefficients, on a
fresh engine and, after a rebuild, on a copy of one (numpy's copies are only 16-byte aligned).
Alignment changes no bit: a copy whose buffers were re-aligned steps to the bits of the original."""

import copy

import numpy as np
import pytest

from mudflow_cli.engine.simd import LANES, LINE, aligned, is_aligned
from sph_cases import tiny_flume_engine


@pytest.mark.parametrize("size", [1, 5, 1001, 40_000])
@pytest.mark.parametrize("dtype", [np.float64, np.int64])
def test_aligned_array_starts_on_a_line_and_holds_the_fill(size, dtype):
    a = aligned(size, 3, dtype)
    assert a.ctypes.data % LINE == 0 and is_aligned(a)
    assert a.dtype == dtype and a.shape == (size,) and a.flags.c_contiguous
    assert np.all(a == 3)
    if size > LANES:                        # every vector of LANES doubles lies in one line
        starts = a.ctypes.data + np.arange(0, size - LANES + 1, LANES) * a.itemsize
        assert np.all(starts // LINE == (starts + LANES * a.itemsize - 1) // LINE)


def _vector_arrays(e):
    near = e.near
    op = e.operator
    out = list(e.slots) + list(e.wall_slots) + [near.ff_f, near.fw_f, op.ff_coef]
    if e.chord_pairs:
        out.append(e._chord[1])
    return out


def test_engine_buffers_are_aligned_fresh_and_after_a_copy_and_keep_the_bits(tmp_path):
    e = tiny_flume_engine(tmp_path, dp=0.01, end_time=0.3)
    assert e.implicit and e.chord_pairs         # the default scheme: every kind of buffer
    for _ in range(5):
        assert e.step(e.next_dt().dt), e.status_reason
    assert all(is_aligned(a) for a in _vector_arrays(e))
    c = copy.deepcopy(e)
    c._lists_valid = False                  # the copy's next step rebuilds its lists
    e._lists_valid = False
    for _ in range(5):
        assert c.step(c.next_dt().dt) and e.step(e.next_dt().dt)
    assert all(is_aligned(a) for a in list(c.slots) + [c.near.ff_f, c.operator.ff_coef])
    for name in ("x", "y", "u", "v", "rho"):
        assert np.array_equal(getattr(c, name), getattr(e, name)), name
