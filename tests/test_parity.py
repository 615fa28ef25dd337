"""train/eval/parity.py: which scenarios count and when a policy is at parity with the LQR."""

import math

from twowheel.train.eval.parity import Figures, parity_scenarios


def test_balance_parity_is_the_tilt_and_both_push_sweeps():
    names = [s.name for s in parity_scenarios("balance", 1)]
    assert names == ["tilt_recovery", "push_forward", "push_sideways"]
    assert {s.kind for s in parity_scenarios("drive", 1)} == {"tracking"}


def test_parity_needs_every_sweep_at_least_the_lqrs():
    nan = math.nan
    lqr = Figures([1.0, 0.7, 0.75], nan, [])
    assert Figures([1.0, 0.9, 0.8], nan, []).at_parity_with(lqr)
    assert not Figures([1.0, 1.0, 0.7], nan, []).at_parity_with(lqr)  # a better mean is not enough


def test_drive_parity_needs_no_more_falls_and_no_larger_tracking_error():
    lqr = Figures([1.0] * 4, 0.20, [])
    assert Figures([1.0] * 4, 0.19, []).at_parity_with(lqr)
    assert not Figures([1.0] * 4, 0.21, []).at_parity_with(lqr)
    assert not Figures([1.0, 1.0, 1.0, 0.9], 0.10, []).at_parity_with(lqr)
    assert not Figures([1.0] * 4, math.inf, []).at_parity_with(lqr)
