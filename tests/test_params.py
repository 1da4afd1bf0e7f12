"""LearningParams: the paper's defaults, validation in one place, immutability."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

import surereach
from surereach import LearningParams, SurereachError


def test_defaults_are_the_papers():
    p = LearningParams()
    assert p.theta_p == 0.4
    assert p.theta_l == 0.2
    assert p.eps_p == 0.075
    assert p.eps_l == 0.2
    assert p.alpha == 0.15
    assert p.lam == 0.6
    assert p.alpha_decay == 0.99


def test_error_type_is_a_value_error():
    assert issubclass(SurereachError, ValueError)
    assert surereach.SurereachError is SurereachError


BAD_VALUES = [
    ("theta_p", 0.0), ("theta_p", -0.4), ("theta_l", 0), ("theta_l", -1e-9),
    ("theta_p", math.inf), ("theta_l", math.nan),
    ("eps_p", -0.01), ("eps_p", 1.5), ("eps_l", math.nan),
    ("alpha", 0.0), ("alpha", 1.0000001), ("alpha", -0.15), ("alpha", math.nan),
    ("lam", 0.0), ("lam", 1.2), ("lam", math.nan),
    ("alpha_decay", 0.0), ("alpha_decay", 1.01), ("alpha_decay", math.inf),
    ("trace_cutoff", 0.0), ("trace_cutoff", 1.0),
    ("weight_floor", -0.1), ("weight_floor", 1.0),
    ("max_weights", 0), ("max_weights", 2.5), ("max_weights", -3),
    ("babble_amplitude", 0.0), ("babble_amplitude", -0.1),
    ("babble_redraw", 0.0), ("babble_redraw", 1.5),
    # wrong types
    ("theta_p", "0.4"), ("theta_l", None), ("alpha", [0.15]), ("lam", True), ("max_weights", "48"),
    ("eps_p", False), ("alpha_decay", complex(0.99, 0)),
    # unknown choices
    ("decay_count", "steps"), ("decay_count", "Trace"), ("decay_count", None),
    ("location_activity", "all"), ("location_activity", ""), ("location_activity", 1),
]


@pytest.mark.parametrize("field,value", BAD_VALUES)
def test_invalid_values_raise_naming_the_field(field, value):
    with pytest.raises(SurereachError) as info:
        LearningParams(**{field: value})
    assert field in str(info.value)


@pytest.mark.parametrize("field,value", [
    ("eps_p", 0.0), ("eps_p", 1.0), ("alpha", 1.0), ("lam", 1.0), ("alpha_decay", 1.0),
    ("weight_floor", 0.0), ("max_weights", 1), ("babble_redraw", 1.0), ("theta_p", 3),
    ("decay_count", "updates"), ("location_activity", "trace"),
])
def test_boundary_values_are_accepted(field, value):
    p = LearningParams(**{field: value})
    assert getattr(p, field) == value


def test_max_weights_integral_float_becomes_int():
    p = LearningParams(max_weights=12.0)
    assert p.max_weights == 12 and isinstance(p.max_weights, int)


@given(st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not (0.0 < v <= 1.0)))
def test_alpha_outside_unit_interval_always_raises(v):
    with pytest.raises(SurereachError, match="alpha"):
        LearningParams(alpha=v)


@given(st.floats(min_value=1e-6, max_value=1.0))
def test_alpha_inside_unit_interval_is_accepted(v):
    assert LearningParams(alpha=v).alpha == v


@given(st.floats(max_value=0.0) | st.just(math.nan) | st.just(-math.inf))
def test_non_positive_thresholds_raise(v):
    for field in ("theta_p", "theta_l"):
        with pytest.raises(SurereachError, match=field):
            LearningParams(**{field: v})


def test_frozen():
    p = LearningParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.theta_p = 0.3  # type: ignore[misc]
    assert p.theta_p == 0.4


def test_replace_validates_and_copies():
    p = LearningParams()
    q = p.replace(theta_p=0.3)
    assert q.theta_p == 0.3 and p.theta_p == 0.4
    with pytest.raises(SurereachError, match="theta_p"):
        p.replace(theta_p=-1.0)


def test_dict_roundtrip_and_unknown_fields():
    p = LearningParams(theta_p=0.3, location_activity="trace", max_weights=7)
    assert LearningParams.from_dict(p.to_dict()) == p
    with pytest.raises(SurereachError, match="thetaP"):
        LearningParams.from_dict({**p.to_dict(), "thetaP": 0.3})


@pytest.mark.parametrize("lam,cutoff", [(0.6, 1e-2), (0.5, 0.25), (0.1, 1e-3), (0.9, 0.5), (1.0, 1e-2)])
def test_trace_length_bounds_the_number_of_active_nodes(lam, cutoff):
    # A node last won s steps ago has activity at most (1 - lam)**s; it stays while >= cutoff.
    p = LearningParams(lam=lam, trace_cutoff=cutoff)
    if lam == 1.0:
        assert p.trace_length == 1
        return
    s_max = 0
    while (1 - lam) ** (s_max + 1) >= cutoff:
        s_max += 1
    assert p.trace_length >= s_max + 1


def test_for_arm_carries_the_paper_s_thresholds_over_by_scale():
    assert surereach.LearningParams.for_arm(surereach.PlanarArm()) == surereach.LearningParams()
    assert surereach.ReachParams.for_arm(surereach.PlanarArm()) == surereach.ReachParams()
    seven = surereach.PlanarArm([2.4 / 7] * 7, joint_limits=(-2.0, 2.0))
    lp = surereach.LearningParams.for_arm(seven, eps_p=0.1)
    assert lp.theta_p == 0.611 and lp.theta_l == 0.276 and lp.eps_p == 0.1
    assert surereach.ReachParams.for_arm(seven, controller="straight").tolerance == 0.276
    small = surereach.PlanarArm([0.5, 0.37])
    assert surereach.LearningParams.for_arm(small).theta_p == 0.327
    assert surereach.ReachParams.for_arm(small).tolerance == 0.1
    # the straight controller keeps its planar defaults on a planar arm
    assert surereach.ReachParams.for_arm(small, controller="straight") == surereach.ReachParams(
        controller="straight", tolerance=0.1, posture_tolerance=0.163)
