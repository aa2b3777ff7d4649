"""Parameter classes: one per method, mirroring the core, defaults from the core."""

from __future__ import annotations

import copy
import inspect
import json
import pickle

import pytest

import spot
from spot import _native

CLASSES = {
    "auto": spot.AutoParams,
    "adaptive": spot.AdaptiveParams,
    "zernike": spot.ZernikeParams,
    "gauss": spot.GaussParams,
    "centroid": spot.CentroidParams,
    "fpga": spot.FpgaParams,
    "fpga-fixed": spot.FpgaFixedParams,
}


def test_one_class_per_method():
    assert set(CLASSES) == set(spot.METHODS)
    for m, cls in CLASSES.items():
        assert spot.params_class(m) is cls and cls.method == m
        assert issubclass(cls, spot.Params) and cls.__doc__ and m in cls.__doc__


@pytest.mark.parametrize("method", spot.METHODS)
def test_defaults_are_the_cores_bit_for_bit(method):
    """The defaults equal `spot params METHOD` of the CLI (the core's
    `MethodConfig::default_for` as serde prints it) and the native config."""
    cls = CLASSES[method]
    p = cls()
    assert p.to_dict() == _native.Config.default(method).tree()
    assert json.loads(p.to_json()) == {"method": method, "params": p.to_dict()}


@pytest.mark.parametrize("method", spot.METHODS)
def test_defaults_match_spot_params_of_the_cli(method, cli, run):
    text = run(cli, "params", method).stdout
    assert json.loads(text) == json.loads(CLASSES[method]().to_json())
    paper = run(cli, "params", method, "--paper-exact").stdout
    assert json.loads(paper) == json.loads(CLASSES[method].paper_exact().to_json())
    keys = run(cli, "params", method, "--keys").stdout.split()
    assert keys == CLASSES[method]().keys()


def test_signature_is_keyword_only_with_the_core_defaults():
    sig = inspect.signature(spot.GaussParams)
    params = list(sig.parameters.values())
    assert all(p.kind in (p.KEYWORD_ONLY, p.VAR_KEYWORD) for p in params)
    d = spot.GaussParams().to_dict()
    assert [p.name for p in params if p.kind == p.KEYWORD_ONLY] == list(d)
    for p in params:
        if p.kind == p.KEYWORD_ONLY:
            assert p.default == d[p.name]
    with pytest.raises(TypeError):
        spot.GaussParams(5)  # positional
    assert "max_iterations" in (spot.GaussParams.__init__.__doc__ or "") or "max_iterations" in str(sig)


def test_paper_exact_presets_differ_where_the_papers_do():
    for m in ("adaptive", "zernike", "fpga", "fpga-fixed"):
        assert CLASSES[m].paper_exact() != CLASSES[m](), m
    for m in ("gauss", "centroid"):
        assert CLASSES[m].paper_exact() == CLASSES[m](), m
    assert spot.ZernikeParams.paper_exact().to_dict() == _native.Config.paper_exact("zernike").tree()


def test_nested_fields_read_and_write_through_attributes():
    p = spot.AdaptiveParams()
    assert p.canny.high_factor == 1.5
    assert isinstance(p.canny, spot.ParamGroup)
    p.canny.high_factor = 2.0
    assert p.canny.high_factor == 2.0 and p.to_dict()["canny"]["high_factor"] == 2.0
    # the other fields of the group keep their values
    assert p.canny.low_factor == spot.AdaptiveParams().canny.low_factor
    p.saturation = 4095
    assert p.saturation == 4095
    p["regions.min_area"] = 9
    assert p.regions.min_area == 9 and p["regions"]["min_area"] == 9
    # an invalid assignment is refused and leaves the object unchanged
    before = p.to_dict()
    with pytest.raises(spot.InvalidParameterError):
        p.blur.sigma = float("nan")
    with pytest.raises(spot.InvalidParameterError):
        p.blur.sigma = -1.0
    assert p.to_dict() == before
    with pytest.raises(spot.UnknownParameterError) as e:
        p.canny.hihg_factor = 3
    assert "canny.high_factor" in e.value.valid
    with pytest.raises(AttributeError, match="fields"):
        p.no_such_field


def test_constructor_forms_agree():
    a = spot.GaussParams(detector={"threshold": {"sigma": 5.0}}, max_iterations=40)
    b = spot.GaussParams(detector__threshold__sigma=5.0, max_iterations=40)
    c = spot.GaussParams(**{"detector.threshold.sigma": 5.0, "max_iterations": 40})
    d = spot.GaussParams().replace(detector__threshold__sigma=5, max_iterations=40)
    assert a == b == c == d
    assert a.detector.background.mesh_cell == spot.GaussParams().detector.background.mesh_cell  # merged, not replaced
    assert a.detector.threshold.floor_quanta == spot.GaussParams().detector.threshold.floor_quanta
    assert a != spot.GaussParams()


def test_unknown_keys_are_errors_naming_the_valid_ones():
    for kw in ({"bogus": 1}, {"detector": {"bogus": 1}}, {"detector__bogus": 1}, {"detector": {"threshold": {"sigma": 5}, "bogus": 1}}):
        with pytest.raises(spot.UnknownParameterError) as e:
            spot.GaussParams(**kw)
        assert "bogus" in str(e.value) and "detector.threshold.sigma" in str(e.value), kw
    with pytest.raises(spot.UnknownParameterError):
        spot.GaussParams.from_dict({"detector": {"bogus": 1}})


def test_invalid_values_are_refused_at_construction():
    for kw in ({"max_iterations": -1}, {"detector__threshold__sigma": float("nan")}, {"detector__threshold__sigma": -2.0},
               {"saturation": -5}, {"model": "square"}):
        with pytest.raises(spot.InvalidParameterError):
            spot.GaussParams(**kw)


def test_enum_valued_fields_switch_variants():
    p = spot.AdaptiveParams()
    scale = p.canny.scale.to_dict()
    assert isinstance(scale, dict) and len(scale) == 1
    q = spot.AdaptiveParams(canny={"scale": scale})  # same variant: merged
    assert q == p
    q = spot.AdaptiveParams(source="blurred", edges="canny")
    assert q.source == "blurred" and q.edges == "canny"
    with pytest.raises(spot.InvalidParameterError):
        spot.AdaptiveParams(edges="telepathy")


def test_to_dict_from_dict_json_round_trip_and_pickle():
    for cls in CLASSES.values():
        for p in (cls(), cls.paper_exact()):
            assert cls.from_dict(p.to_dict()) == p
            assert cls.from_json(p.to_json()) == p
            assert cls.from_dict(json.loads(p.to_json())) == p  # the {"method", "params"} form
            assert pickle.loads(pickle.dumps(p)) == p
            assert copy.deepcopy(p) == p and p.copy() == p
    with pytest.raises(spot.ParameterError, match="gauss"):
        spot.CentroidParams.from_dict({"method": "gauss", "params": {}})
    # to_dict is a copy
    p = spot.GaussParams()
    d = p.to_dict()
    d["max_iterations"] = 1
    assert p.max_iterations != 1


def test_repr_is_readable_and_reconstructs():
    assert repr(spot.GaussParams()) == "GaussParams()"
    p = spot.GaussParams(max_iterations=40, detector={"threshold": {"sigma": 5.0}})
    r = repr(p)
    assert r == "GaussParams(detector={'threshold': {'sigma': 5.0}}, max_iterations=40)"
    assert eval(r, {"GaussParams": spot.GaussParams}) == p
    for cls in CLASSES.values():
        q = cls.paper_exact()
        assert eval(repr(q), {cls.__name__: cls}) == q
    s = str(p)
    assert "* max_iterations = 40" in s and "  detector.background.mesh_cell = 64" in s


def test_keys_match_the_leaves():
    p = spot.AdaptiveParams()
    keys = p.keys()
    assert "canny.high_factor" in keys and "saturation" in keys
    for k in keys:
        p[k]  # every key is readable
    assert len(keys) == len(set(keys))
