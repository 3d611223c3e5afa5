"""The method registry: a new synthesis method is one module plus one registration, nothing else."""

import dataclasses

import control as ct
import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.synthesis import Design, DesignModelInfo, Status
from robust_hsv.synthesis.registry import get_method, methods, register_method, unregister_method
from robust_hsv.synthesis.specs import SPEC_CLASSES, spec_from_dict, spec_stations, synthesize


@dataclasses.dataclass(frozen=True)
class PitchGainSpec:
    """A toy method: static theta/q gains measured by the gyros at one station."""

    name: str = "pitch_gain"
    k_theta: float = 3.0
    k_q: float = 0.5
    station: float = 735.0

    def sensor_stations(self):
        return (self.station,)

    def to_dict(self):
        return {**dataclasses.asdict(self), "method": "pitch_gain_test"}


def design_pitch_gain(members, spec):
    """Static theta/q feedback from the pitch sensors."""
    th, q = f"theta_x{spec.station:g}", f"q_x{spec.station:g}"
    K = ct.ss([], [], [], [[spec.k_theta, spec.k_q]], inputs=[th, q], outputs=["delta_cmd"])
    m = list(members)[0]
    info = DesignModelInfo(
        members=((m.mach, m.alpha0),), states=(), h="drop", elastic_modes=(), unmodelled="none", scaling="none"
    )
    return Design(
        spec.name, "pitch_gain_test", K, info, spec.to_dict(), Status.OPTIMAL, {}, data_identity=m.data_identity
    )


@pytest.fixture
def toy_method():
    register_method("pitch_gain_test", PitchGainSpec, design_pitch_gain)
    yield
    unregister_method("pitch_gain_test")


def test_a_method_registered_from_outside_is_a_spec_file_method_and_a_designer(toy_method):
    assert "pitch_gain_test" in SPEC_CLASSES and "pitch_gain_test" in methods()
    spec = spec_from_dict({"method": "pitch_gain_test", "name": "pg", "k_theta": 2.0}, "<test>")
    assert isinstance(spec, PitchGainSpec) and spec_stations(spec) == (735.0,)
    fam = rh.family(machs=[6], alpha0s=[2], sensor_stations=spec_stations(spec))
    d = synthesize(spec, fam)
    assert d.ok and d.method == "pitch_gain_test"
    r = rh.validate(d, fam, robust=False)  # validation needs nothing of the method
    assert r.members[0].margins is not None
    assert get_method("pitch_gain_test").summary.startswith("Static theta/q feedback")


def test_registry_refuses_what_it_cannot_use():
    with pytest.raises(ValueError, match="registered already"):
        register_method("lqr", PitchGainSpec, design_pitch_gain)
    with pytest.raises(ValueError, match="dataclass with a 'name' field"):
        register_method("x_test", dict, design_pitch_gain)
    with pytest.raises(ValueError, match="callable"):
        register_method("x_test", PitchGainSpec, 3)
    with pytest.raises(ValueError, match="unknown synthesis method 'nope'"):
        get_method("nope")
    with pytest.raises(TypeError, match="not a design spec"):
        synthesize(object(), [])
    assert set(methods()) >= {"lqr", "hinf", "hinf_state", "lmi"}
    assert np.all([m.summary for m in methods().values()])


def test_two_specs_with_one_name_are_refused(tmp_path, capsys):
    """Two specs with the same name would overwrite each other's output: refused in a folder and on the CLI."""
    from robust_hsv.cli import main
    from robust_hsv.synthesis.specs import SpecFileError, reference_specs

    for f in ("a.toml", "b.toml"):
        (tmp_path / f).write_text('name = "same"\nmethod = "lqr"\n')
    with pytest.raises(SpecFileError, match=r"design name\(s\) used twice: \['same'\]"):
        reference_specs(tmp_path)
    rc = main(["design", str(tmp_path / "a.toml"), str(tmp_path / "b.toml"), "--out", str(tmp_path / "o")])
    assert rc == 2 and "used by more than one spec file: ['same']" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
