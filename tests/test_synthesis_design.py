"""Design records: save/load round trip bit for bit, refusal of other data or bad fields; spec files."""

import re
import json

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.synthesis import (
    Design,
    DesignFileError,
    LQRSpec,
    Status,
    design_lqr,
    load_design,
    save_design,
)
from robust_hsv.synthesis.specs import SpecFileError, load_spec, spec_from_dict, spec_stations

FAM = rh.family(sensor_stations=(735.0,))


@pytest.fixture(scope="module")
def designs(ref_designs):
    return list(ref_designs.values())


def test_reference_specs_have_one_of_each_method(designs):
    assert {d.method for d in designs} >= {"lqr", "hinf", "lmi"}
    assert all(d.ok for d in designs)


def test_round_trip_bit_for_bit(designs, tmp_path):
    for d in designs:
        p = save_design(d, tmp_path / f"{d.name}.json")
        e = load_design(p)
        for X in "ABCD":
            assert np.array_equal(getattr(e.controller, X), getattr(d.controller, X))
        assert e.measures == d.measures and e.status is d.status and e.model == d.model
        assert e.data_identity == d.data_identity
    assert not list(tmp_path.glob(".*tmp"))


def test_refuses_other_plant_data(designs, tmp_path, data_copy):
    p = save_design(designs[0], tmp_path / "d.json")
    f = data_copy / "mach6" / "A22.csv"
    f.write_text(f.read_text().replace("-1.6946E-01", "-1.6947E-01"))
    with pytest.raises(DesignFileError, match="made for other plant data"):
        load_design(p, data=data_copy)


@pytest.mark.parametrize(
    "edit,needle",
    [
        (lambda o: o.update(schema=99), "schema 99"),
        (lambda o: o.update(status="great"), "status 'great' is not one of"),
        (lambda o: o["controller"].update(D=[[1.0, "x"]]), "controller.D"),
        (lambda o: o["controller"].update(D=[[1.0]]), r"controller.D must be a finite 1x"),
        (lambda o: o.pop("model"), "field 'model'"),
    ],
)
def test_bad_fields(designs, tmp_path, edit, needle):
    p = save_design(designs[0], tmp_path / "d.json")
    o = json.loads(p.read_text())
    edit(o)
    p.write_text(json.dumps(o))
    with pytest.raises(DesignFileError, match=needle):
        load_design(p)


def _neg(M):
    return [[-x for x in row] for row in M]


def _swap01(o):
    ins = o["controller"]["inputs"]
    ins[0], ins[1] = ins[1], ins[0]


@pytest.mark.parametrize(
    "which, edit, needle",
    [
        ("lqr_m6", lambda o: o["controller"].update(D=_neg(o["controller"]["D"])), "is unstable"),
        ("lqr_m6", _swap01, "is unstable"),
        ("hinf_m10_x735", lambda o: o["controller"]["A"][0].__setitem__(0, 1e3), "is unstable"),
        ("lqr_m6", lambda o: o["controller"]["inputs"].__setitem__(1, o["controller"]["inputs"][0]), "twice"),
        ("lqr_m6", lambda o: o["controller"].update(outputs=["delta"]), "one output 'delta_cmd'"),
        ("lqr_m6", lambda o: o["controller"]["inputs"].__setitem__(0, "thrust"), "neither plant states nor sensor"),
        ("lqr_m6", lambda o: o.update(method="magic"), "method 'magic' is not a synthesis method"),
        ("lqr_m6", lambda o: o["model"].update(members=[[6.0]]), "pairs"),
        ("lqr_m6", lambda o: o["model"].update(elastic_modes=[9]), "modes 1..7"),
        ("lqr_m6", lambda o: o["model"].update(h="maybe"), "model.h must be one of"),
        ("tuned_scheduled", lambda o: o["schedule"][1]["controller"].update(D=[[5.0, 5.0, 5.0, 5.0]]), "Mach 10"),
    ],
)
def test_an_edited_design_file_is_refused(ref_designs, tmp_path, which, edit, needle):
    """A file whose controller or metadata was edited does not load as what its status says. An edited
    controller is caught by its digest; with the digest forged to match, the checks behind it (signals,
    the re-closed loop) still catch it."""
    from robust_hsv.synthesis.design import _digests

    p = save_design(ref_designs[which], tmp_path / "d.json")
    assert load_design(p).ok  # as saved: loads, its recorded checks hold
    o = json.loads(p.read_text())
    before = _digests(o)
    edit(o)
    if _digests(o) != before:
        p.write_text(json.dumps(o))
        # the digest, unless the edit is caught first by a check of the controller's form (a repeated input)
        with pytest.raises(DesignFileError, match=f"edited after the design was made|{needle}"):
            load_design(p)
        o["digest"] = _digests(o)  # a forger who also rewrites the digest
    p.write_text(json.dumps(o))
    with pytest.raises(DesignFileError, match=needle) as e:
        load_design(p)
    assert str(p) in str(e.value)


def test_not_json(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("{not json")
    with pytest.raises(DesignFileError, match="not valid JSON"):
        load_design(p)
    with pytest.raises(DesignFileError, match="no such file"):
        load_design(tmp_path / "none.json")


def test_status_and_controller_agree():
    d = design_lqr(FAM, LQRSpec())
    with pytest.raises(ValueError, match="must not carry a controller"):
        Design("x", "lqr", d.controller, d.model, {}, Status.INFEASIBLE)
    with pytest.raises(ValueError, match="needs a controller"):
        Design("x", "lqr", None, d.model, {}, Status.OPTIMAL)


def test_spec_file_errors(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('name = "x"\nmethod = "lqr"\nQ = {theta = 1.0}\nRR = 2.0\n')
    with pytest.raises(SpecFileError, match=r"unknown key 'RR' for method 'lqr'; allowed: \["):
        load_spec(p)
    p.write_text('name = "x"\nmethod = "pid"\n')
    from robust_hsv.synthesis import methods

    allowed = re.escape(str(sorted(methods())))  # the registry's methods, listed in the message
    with pytest.raises(SpecFileError, match=r"'method' must be one of " + allowed):
        load_spec(p)
    p.write_text('name = "x"\nmethod = "lmi"\n[region]\nmin_damping = 2.0\n')
    with pytest.raises(SpecFileError, match="min_damping must be in"):
        load_spec(p)
    p.write_text('name = "x" method')
    with pytest.raises(SpecFileError, match="not valid TOML"):
        load_spec(p)
    assert spec_stations(spec_from_dict({"method": "hinf", "station": 646})) == (646.0,)
