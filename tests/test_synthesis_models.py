"""Design models: the kept dynamics are exactly the full model's; residualization matches DC."""

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.synthesis import design_model, kept_states

FAM = rh.family()


def test_kept_dynamics_are_exactly_the_full_models():
    m = FAM.at(10, 0)
    dm = design_model(m, elastic_modes=(1, 2))
    assert dm.states == ("theta", "eta1", "eta2", "hdot", "thetadot", "eta1dot", "eta2dot", "a1", "a2", "a3")
    idx = [rh.STATE_NAMES.index(s) for s in dm.states]
    assert np.array_equal(dm.sys.A, m.A[np.ix_(idx, idx)])
    assert np.array_equal(dm.sys.B, m.B[idx])
    assert np.array_equal(dm.sys.C, m.C[:, idx])
    assert list(dm.sys.output_labels) == list(m.sys.output_labels)


def test_h_keep_and_all_modes_is_the_full_model():
    m = FAM.at(6, 2)
    dm = design_model(m, elastic_modes=range(1, 8), h="keep")
    assert dm.states == rh.STATE_NAMES and np.array_equal(dm.sys.A, m.A)


def test_embed_gain_zero_elsewhere():
    dm = design_model(FAM[0], elastic_modes=(2,))
    F = dm.embed_gain(np.arange(1, len(dm.states) + 1, dtype=float))
    assert F.shape == (1, 21)
    assert F[0, rh.STATE_NAMES.index("eta2dot")] == dm.states.index("eta2dot") + 1
    for s in ("h", "eta1", "eta3", "eta7dot"):
        assert F[0, rh.STATE_NAMES.index(s)] == 0.0


def test_residualization_matches_the_dc_gain():
    """Residualizing modes 3-7 keeps the DC gain from delta_cmd to the pitch sensor; truncation does not."""
    m = FAM.at(6, 2)
    out = ["theta_x735", "az_x735"]
    full = design_model(m, elastic_modes=range(1, 8), outputs=out)
    res = design_model(m, elastic_modes=(1, 2), unmodelled="residualize", outputs=out)
    tru = design_model(m, elastic_modes=(1, 2), unmodelled="truncate", outputs=out)

    def dc(sys):
        # the design models contain the (unstable) rigid modes: compare C (sI - A)^-1 B + D at s = 0.5j
        s = 0.5j
        return sys.C @ np.linalg.solve(s * np.eye(sys.nstates) - sys.A, sys.B) + sys.D

    err_res = np.abs(dc(res.sys) - dc(full.sys)) / np.abs(dc(full.sys))
    err_tru = np.abs(dc(tru.sys) - dc(full.sys)) / np.abs(dc(full.sys))
    assert np.all(err_res < err_tru)
    assert np.all(err_res < 1e-2)


def test_design_model_bad_input():
    with pytest.raises(ValueError, match="integers 1..7"):
        kept_states((0, 8))
    with pytest.raises(ValueError, match="h must be one of"):
        kept_states((1,), h="residualize")
    with pytest.raises(ValueError, match="unmodelled must be one of"):
        design_model(FAM[0], unmodelled="ignore")
    with pytest.raises(TypeError, match="family Member"):
        design_model(rh.plant(6))
