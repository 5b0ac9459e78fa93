"""The one parameter spec: validation is all-or-nothing with reasons."""
import math

import pytest

from app.control.params import PARAM_SPECS, SPEC_BY_MAVLINK_ID, ParamError, default_gains, updated_gains


def test_defaults_are_inside_their_own_ranges_and_ids_fit_mavlink():
    for p in PARAM_SPECS:
        assert p.min <= p.default <= p.max, p.name
        assert len(p.mavlink_id) <= 16 and p.mavlink_id.isupper()
    assert len(SPEC_BY_MAVLINK_ID) == len(PARAM_SPECS)


def test_update_is_all_or_nothing_with_every_reason():
    g = default_gains()
    with pytest.raises(ParamError) as err:
        updated_gains(g, {"obs_h": 45.0, "obs_c": 9.0, "bogus": 1})
    assert len(err.value.reasons) == 2
    assert "obs_c" in str(err.value) and "bogus" in str(err.value)
    assert g["obs_h"] == 14.0  # untouched (the default)


@pytest.mark.parametrize("value", [math.nan, math.inf, "7", None, 0.5])
def test_bad_values_are_refused(value):
    with pytest.raises(ParamError):
        updated_gains(default_gains(), {"comp_en": value})  # 0.5 is not a whole number


def test_good_update_returns_a_new_mapping():
    g = default_gains()
    new = updated_gains(g, {"obs_h": 45})
    assert new["obs_h"] == 45.0 and g["obs_h"] == 14.0
    with pytest.raises(TypeError):
        new["obs_h"] = 1.0  # immutable
