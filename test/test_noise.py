"""Noise drawn in blocks is the noise drawn one step at a time, value for value."""
import numpy as np

from rths_nodes.noise import NormalRows


def test_rows_equal_the_draws_one_call_at_a_time():
    one_by_one = np.random.Generator(np.random.PCG64(np.random.SeedSequence([3, 2])))
    rows = NormalRows(np.random.Generator(np.random.PCG64(np.random.SeedSequence([3, 2]))),
                      5, rows=7)
    for _ in range(30):                 # crosses four block boundaries
        assert np.array_equal(rows.next(), one_by_one.standard_normal(5))


def test_row_width():
    rows = NormalRows(np.random.default_rng(0), 12, rows=2)
    assert [rows.next().shape for _ in range(3)] == [(12,)] * 3


def test_scaled_rows_are_the_standard_rows_times_the_scale_bit_for_bit():
    def rng():
        return np.random.Generator(np.random.PCG64(np.random.SeedSequence([3, 2])))
    standard, scaled = NormalRows(rng(), 5, rows=7), NormalRows(rng(), 5, rows=7, scale=0.3)
    for _ in range(10):
        assert np.array_equal(scaled.next(), standard.next() * 0.3)
    assert np.array_equal(scaled.take(20), standard.take(20) * 0.3)
