"""The verification suite's EOC check is two-sided: [theory - 0.1, theory + 0.3]."""

from __future__ import annotations

import math

from fode.reproduce import verification as report


def test_eoc_check_is_two_sided_with_the_stated_band():
    assert report.EOC_TOLERANCE == 0.1 and report.EOC_UPPER_TOLERANCE == 0.3
    assert report.eoc_passed(2.0, 1.91) and report.eoc_passed(2.0, 2.29)
    assert not report.eoc_passed(2.0, 1.89)
    # an order well above theory (a claimed 1 + a where the method gives 2) is a failure
    assert not report.eoc_passed(1.5, 2.0) and not report.eoc_passed(2.0, 2.31)
    assert not report.eoc_passed(2.0, math.inf) and not report.eoc_passed(2.0, None)
