"""Sensor outputs at a fuselage station: interpolation, slope sign, and acceleration, each checked independently."""

import numpy as np
import pytest

import robust_hsv as rh


def test_spline_passes_through_table1(data):
    for i, x in enumerate(data.stations_in):
        np.testing.assert_allclose(rh.mode_shape_at(data, x), data.mode_shapes.values[i], rtol=0, atol=1e-15)


def test_slope_matches_a_finite_difference(data):
    x, h = 735.0, 0.01
    fd = (rh.mode_shape_at(data, x + h) - rh.mode_shape_at(data, x - h)) / (2 * h)
    np.testing.assert_allclose(rh.mode_slope_at(data, x), fd, rtol=1e-6, atol=1e-12)
    # between 646 and 824 in mode 1 goes from -2.7046e-02 to -4.6125e-02 (Table 1): slope about -1.07e-4 rad per unit
    assert rh.mode_slope_at(data, 735.0)[0] == pytest.approx((-4.6125e-02 + 2.7046e-02) / 178.0, rel=0.1)


def test_attitude_sensor_sign(data):
    """A unit eta_j raises the centreline by phi_j(x); if phi_j increases aft, the local nose goes down."""
    G = rh.plant(6, sensor_stations=735)
    Ct = G.C[G.output_index["theta_x735"]]
    Cq = G.C[G.output_index["q_x735"]]
    # MODEL-NOTES "Sensors": theta - sum_j phi_j'(x) eta_j, pitch rate likewise (unit weight on theta, q)
    assert Ct[1] == 1.0 and Cq[10] == 1.0
    np.testing.assert_array_equal(Ct[2:9], -rh.mode_slope_at(data, 735.0))
    np.testing.assert_array_equal(Cq[11:18], -rh.mode_slope_at(data, 735.0))


def test_acceleration_is_second_derivative_of_displacement(data):
    """az_x = d^2/dt^2 of z(x) = h + (x_cg - x) theta + sum phi_j eta_j, i.e. C_z A^2 (C_z A B = 0 here)."""
    x = 1001.0
    G = rh.plant(10, alpha0=0.0, sensor_stations=x)
    Cz = np.zeros(21)
    Cz[0] = 1.0
    Cz[1] = data.vehicle.cg_station_in - x
    Cz[2:9] = rh.mode_shape_at(data, x)
    row = G.C[G.output_index["az_x1001"]]
    np.testing.assert_allclose(row, Cz @ G.A @ G.A, rtol=1e-12, atol=1e-9)
    assert G.D[G.output_index["az_x1001"], 0] == pytest.approx(Cz @ G.A @ G.B[:, 0], abs=0)


def test_station_outside_the_data_is_refused(data):
    with pytest.raises(ValueError, match=r"outside the mode-shape data \[47, 1711\]"):
        rh.plant(6, sensor_stations=20.0)
    with pytest.raises(ValueError, match="number of inches"):
        rh.plant(6, sensor_stations="nose")
