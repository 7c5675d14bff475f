"""Datasheet-unit conversions (core/units.py), by hand."""

import math

from gnss_ins_fusion.core.nav import units
import pytest


def test_deg():
    assert units.deg(180.0) == pytest.approx(math.pi, rel=1e-15)
    assert units.deg(-90.0) == pytest.approx(-math.pi / 2.0, rel=1e-15)
    assert units.DEG == pytest.approx(math.pi / 180.0, rel=1e-15)


def test_arw():
    # 1 deg/sqrt(h) = (pi/180) rad / sqrt(3600 s) = (pi/180)/60 rad/sqrt(s)
    assert units.arw_to_si(1.0) == pytest.approx((math.pi / 180.0) / 60.0, rel=1e-15)
    assert units.arw_to_si(0.15) == pytest.approx(0.15 * math.pi / 180.0 / 60.0, rel=1e-15)
    # variance check: after 1 h, the angle sigma is 1 deg
    sigma_1h = units.arw_to_si(1.0) * math.sqrt(3600.0)
    assert sigma_1h == pytest.approx(math.radians(1.0), rel=1e-15)


def test_vrw():
    # 1 m/s/sqrt(h) = 1/60 m/s/sqrt(s)
    assert units.vrw_to_si(1.0) == pytest.approx(1.0 / 60.0, rel=1e-15)
    assert units.vrw_to_si(0.03) * math.sqrt(3600.0) == pytest.approx(0.03, rel=1e-15)


def test_deg_per_hour():
    assert units.deg_per_h_to_si(3600.0) == pytest.approx(math.pi / 180.0, rel=1e-15)
    # Earth rate 15.041 deg/h ~ 7.292e-5 rad/s
    assert units.deg_per_h_to_si(15.041067) == pytest.approx(7.292115e-5, rel=1e-6)


def test_mg_ug():
    assert units.G0 == 9.80665
    assert units.mg_to_si(1.0) == pytest.approx(9.80665e-3, rel=1e-15)
    assert units.mg_to_si(1000.0) == pytest.approx(9.80665, rel=1e-15)
    assert units.ug_to_si(1.0) == pytest.approx(9.80665e-6, rel=1e-15)
    assert units.ug_to_si(1000.0) == pytest.approx(units.mg_to_si(1.0), rel=1e-15)


def test_ppm():
    assert units.ppm_to_si(1.0) == pytest.approx(1e-6, rel=1e-15)
    assert units.ppm_to_si(500.0) == pytest.approx(5e-4, rel=1e-15)
    assert units.ppm_to_si(0.0) == 0.0


def test_mrad():
    from gnss_ins_fusion.core.nav import units
    assert units.mrad_to_si(2.5) == 2.5e-3
