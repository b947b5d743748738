"""The estimator step's cheap views of the work buffer (``ukf.layout.innovation_views``).

The adaptive R reads the innovation y and its covariance S of the last update from
the UKF's work buffer; ``innovation_views`` must be the very memory of parts 18 (y)
and 11 (S) of ``layout.work_views``, the layout's one declaration of the buffer. The
views are laid out for every measurement row (a step with m rows uses their leading
entries), so they do not depend on m.
"""

from __future__ import annotations

import numpy as np
import pytest

from vehicle_state_estimator.ukf.layout import innovation_views, work_size, work_views


@pytest.mark.parametrize(("n", "mfull"), [(4, 3), (5, 4), (11, 6), (12, 7)])
def test_innovation_views_are_the_work_views_y_and_s(n, mfull):
    work = np.arange(float(work_size(n, mfull)))  # every entry its own offset
    views = work_views(work, n, mfull)
    y, S = innovation_views(work, n, mfull)
    assert y.shape == (mfull,) and S.shape == (mfull, mfull)
    np.testing.assert_array_equal(y, views[18])
    np.testing.assert_array_equal(S, views[11])
    # the same memory: a write through one view shows in the other
    y[-1] = -1.0
    S[-1, 0] = -2.0
    assert views[18][-1] == -1.0 and views[11][-1, 0] == -2.0


@pytest.mark.parametrize(("n", "mfull"), [(4, 3), (12, 7)])
def test_work_views_do_not_overlap_and_fill_the_buffer(n, mfull):
    """Every entry of the work buffer belongs to exactly one of the 19 views."""
    work = np.zeros(work_size(n, mfull))
    views = work_views(work, n, mfull)
    for k, view in enumerate(views):
        view += 2.0**k  # a distinct bit per view: an overlap would add two bits
    bits = work.astype(np.int64)
    assert np.all(bits > 0)  # no entry outside every view
    assert np.all(bits & (bits - 1) == 0)  # one bit each: no two views share an entry
