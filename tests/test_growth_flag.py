"""The non-spherical flag of a dynamic run, on made-up histories: it measures the spread against the run's own
radial amplitude, so a shell driven from rest is not flagged by round-off and a released one is flagged when its
shape motion passes 1 % of the released displacement."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.post.nonspherical import FLAG_FRACTION, growth_report

T = np.linspace(0.0, 10.0, 201)


@pytest.mark.fast
def test_a_shell_driven_from_rest_is_not_flagged_by_round_off():
    """Driven from rest, the initial displacement is zero (or round-off): a spread of 1e-12 R_I against a driven
    amplitude of 1e-3 R_I is spherical motion, and was once flagged at t = 0 against a zero threshold."""
    displacement = 1e-3 * np.sin(T) * (1 - np.exp(-T))
    displacement[0] = 1e-15
    report = growth_report(T, np.full_like(T, 1e-12), {2: np.full_like(T, 1e-12)}, displacement)
    assert not report["flagged"]
    assert report["flag_threshold"] == pytest.approx(FLAG_FRACTION * np.abs(displacement).max())


@pytest.mark.fast
def test_a_released_shell_is_flagged_when_its_shape_passes_one_percent():
    """Released from 0.05 R_I with degree 4 growing e-fold per unit time from 1e-6: the flag trips at the first
    sample above 5e-4 R_I, ln(500)/1 = 6.21 time units in, and the growth factor is the amplitude's."""
    displacement = 0.05 * np.cos(T)
    amplitude = 1e-6 * np.exp(T)
    report = growth_report(T, amplitude, {4: amplitude}, displacement)
    first = T[np.argmax(amplitude > FLAG_FRACTION * 0.05)]
    assert report["flagged"] and report["flag_time"] == first
    assert first == pytest.approx(np.log(500.0), abs=T[1])
    assert report["degrees"]["4"]["growth_factor"] == pytest.approx(np.exp(10.0), rel=1e-12)
    assert report["dominant_degree"] == 4


@pytest.mark.fast
def test_a_seeded_shell_is_flagged_when_its_shapes_grow_not_for_the_seed():
    """Driven with every shape seeded at 3e-5 R_I (above 1 % of a 2e-3 R_I amplitude from the start), a seed that
    only beats is not flagged; one growing by 1.3 a time unit is flagged once it has doubled, ln(2)/ln(1.3) in."""
    displacement = 2e-3 * np.sin(T)
    beating = 3e-5 * (1 + 0.3 * np.sin(0.7 * T))
    assert not growth_report(T, beating, {2: beating}, displacement)["flagged"]
    growing = 3e-5 * 1.3 ** T
    report = growth_report(T, growing, {2: growing}, displacement)
    assert report["flagged"] and report["flag_time"] == pytest.approx(np.log(2) / np.log(1.3), abs=T[1])
