"""The estimator step's cheap views of the work buffer (``ukf.layout.innovation_views``).

The adaptive R reads the innovation y and its covariance S of the last update from
the UKF's work buffer; ``innovation_views`` must be the very memory of parts 18 (y)
and 11 (S) of ``layout.work_views``, the layout's one declaration of the buffer.
"""

from __future__ import annotations

import numpy as np
import pytest

from vehicle_state_estimator.ukf.layout import innovation_views, work_size, work_views


@pytest.mark.parametrize(("n", "mfull"), [(4, 3), (5, 4), (11, 6), (12, 7)])
def test_innovation_views_are_the_work_views_y_and_s(n, mfull):
    work = np.arange(float(work_size(n, mfull)))  # every entry its own offset
    for m in range(1, mfull + 1):
        views = work_views(work, n, m, mfull)
        y, S = innovation_views(work, n, m, mfull)
        assert y.shape == (m,) and S.shape == (m, m)
        np.testing.assert_array_equal(y, views[18])
        np.testing.assert_array_equal(S, views[11])
        # the same memory: a write through one view shows in the other
        y[-1] = -1.0
        S[-1, 0] = -2.0
        assert views[18][-1] == -1.0 and views[11][-1, 0] == -2.0
        work[:] = np.arange(float(work.size))
