import numpy as np
import pytest

from bench.kernels import hankel, split_shifted
from bench.kernels.hankel import check_columns


class TestHankel:
    def test_entries_follow_the_convention(self):
        y = np.arange(10.0)
        h = hankel(y, 4)
        assert h.shape == (6, 5)  # r = N - c rows, c + 1 columns
        for i in range(6):
            for j in range(5):
                assert h[i, j] == y[i + j]
        # sample 0 first, the last sample closes the last anti-diagonal: all N used once there
        assert h[0, 0] == y[0] and h[-1, -1] == y[-1]

    def test_split_shifted_is_one_sample_shift(self):
        h = hankel(np.arange(12.0), 5)
        h1, h2 = split_shifted(h)
        assert h1.shape == h2.shape == (7, 5)
        np.testing.assert_array_equal(h2, h1 + 1.0)  # y = k, so a shift adds one

    def test_batched_equals_single(self, rng):
        y = rng.standard_normal((3, 2, 30))
        hb = hankel(y, 11)
        for idx in np.ndindex(3, 2):
            np.testing.assert_array_equal(hb[idx], hankel(y[idx], 11))

    @pytest.mark.parametrize("columns", [0, 30])
    def test_bad_column_count(self, columns):
        with pytest.raises(ValueError, match=f"columns={columns}"):
            hankel(np.zeros(30), columns)

    def test_check_columns_rule(self):
        check_columns(200, 196, 4)
        with pytest.raises(ValueError, match="columns=197"):
            check_columns(200, 197, 4)
        with pytest.raises(ValueError, match="columns=3"):
            check_columns(200, 3, 4)
