"""thinsection.minerals: registry contents, published indices at 589.3 nm, float/array
behaviour, and errors (ValueError naming the offending value)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pytest

import thinsection
from thinsection import Medium, Mineral, UnknownMaterialError, _core, media, minerals

MINERALS = [
    "calcite", "quartz", "quartz_left", "corundum", "rutile", "fluorapatite", "beryl",
    "zircon", "tourmaline", "nepheline", "dolomite", "magnesite", "siderite",
]  # fmt: skip

# n_o, n_e at 589.3 nm: published values (the sources of docs/sources.md: Ghosh 1999 for
# calcite and quartz, the handbooks for the others), the n_D anchors of the one-term
# fits, and the Handbook of Mineralogy n_D of the scaled carbonates.
PUBLISHED_ND = {
    "calcite": (1.65834, 1.48613),
    "quartz": (1.54421, 1.55331),
    "quartz_left": (1.54421, 1.55331),
    "corundum": (1.76808, 1.76000),
    "rutile": (2.61291, 2.90865),
    "fluorapatite": (1.63335, 1.63134),
    "beryl": (1.570, 1.566),
    "zircon": (1.925, 1.984),
    "tourmaline": (1.640, 1.620),
    "nepheline": (1.537, 1.533),
    "dolomite": (1.680, 1.500),
    "magnesite": (1.700, 1.509),
    "siderite": (1.875, 1.633),
}
SIGNS = {
    "calcite": "-", "quartz": "+", "quartz_left": "+", "corundum": "-", "rutile": "+", "fluorapatite": "-", "beryl": "-",
    "zircon": "+", "tourmaline": "-", "nepheline": "-", "dolomite": "-", "magnesite": "-", "siderite": "-",
}  # fmt: skip
RANGES = {"rutile": (430.0, 1530.0), "fluorapatite": (400.0, 1000.0), "calcite": (204.0, 2172.0)}


def test_registry_is_a_mapping_in_registry_order():
    assert isinstance(minerals, Mapping)
    # The uniaxial minerals first, then the biaxial ones.
    assert list(minerals)[:13] == MINERALS
    assert len(minerals) >= 13 + 22
    assert list(minerals.keys())[:13] == MINERALS
    assert all(isinstance(m, Mineral) for m in list(minerals.values())[:13])
    assert list(minerals)[13] == "penninite"  # the anomalous chlorite (tests/python/test_phases.py)
    assert list(minerals)[14] == "micrite"  # calcite's optics for the fine calcite of limestones
    assert minerals["micrite"].indices(589.3) == minerals["calcite"].indices(589.3)
    assert all(isinstance(m, thinsection.BiaxialMineral) for m in list(minerals.values())[15:])
    assert "calcite" in minerals and "Calcite" in minerals and "unobtainium" not in minerals
    assert 3 not in minerals
    assert thinsection.minerals is minerals


def test_names_are_case_and_separator_insensitive_with_aliases():
    assert minerals["CALCITE"] is minerals["calcite"]
    assert minerals["sapphire"].name == "corundum"
    assert minerals["apatite"].name == "fluorapatite"
    assert media["Canada Balsam"] is media["canada-balsam"] is media["canada_balsam"]
    assert media["N-BK7"].name == "bk7"


@pytest.mark.parametrize("name", MINERALS)
def test_indices_at_sodium_d_match_published(name):
    m = minerals[name]
    n_o, n_e = PUBLISHED_ND[name]
    assert m.n_o(589.3) == pytest.approx(n_o, abs=1e-4)
    assert m.n_e(589.3) == pytest.approx(n_e, abs=1e-4)
    assert m.birefringence(589.3) == pytest.approx(n_e - n_o, abs=2e-4)


def test_published_birefringence():
    assert minerals["calcite"].birefringence(589.3) == pytest.approx(-0.17221, abs=1e-4)
    assert minerals["quartz"].birefringence(589.3) == pytest.approx(0.00910, abs=1e-4)


@pytest.mark.parametrize("name", MINERALS)
def test_metadata(name):
    m = minerals[name]
    assert m.name == name
    assert m.sign == SIGNS[name]
    assert (m.birefringence(589.3) > 0) == (m.sign == "+")
    lo, hi = m.valid_range_nm
    assert 0 < lo < 589.3 < hi
    assert isinstance(m.source, str) and len(m.source) > 10
    if name in RANGES:
        assert m.valid_range_nm == RANGES[name]
    assert name in repr(m)


def test_media():
    assert list(media) == ["air", "canada_balsam", "bk7", "soda_lime_glass"]
    assert all(isinstance(m, Medium) for m in media.values())
    assert media["bk7"].n(589.3) == pytest.approx(1.51673, abs=1e-5)
    assert media["canada_balsam"].n(589.3) == pytest.approx(1.540, abs=1e-4)
    assert media["air"].n(589.3) == 1.0
    assert media["soda_lime_glass"].n(589.3) == pytest.approx(1.5233, abs=1e-4)
    # Normal dispersion: blue refracts more.
    for m in media.values():
        if m.name != "air":
            assert m.n(450.0) > m.n(650.0)
    assert "calcite" not in media and "air" not in minerals


def test_float_in_float_out():
    m = minerals["quartz"]
    for wl in (589.3, 589, np.float64(589.3), np.float32(589.3), np.array(589.3)):
        v = m.n_o(wl)
        assert type(v) is float
    assert type(m.birefringence(550)) is float
    n_o, n_e = m.indices(589.3)
    assert type(n_o) is float and type(n_e) is float


@pytest.mark.parametrize("shape", [(5,), (2, 3), (1, 1, 4), (0,)])
def test_array_in_array_of_same_shape_out(shape):
    m = minerals["calcite"]
    wl = np.linspace(400.0, 700.0, math.prod(shape)).reshape(shape)
    n_o = m.n_o(wl)
    assert isinstance(n_o, np.ndarray) and n_o.shape == shape and n_o.dtype == np.float64
    expected = np.array([m.n_o(float(w)) for w in wl.ravel()]).reshape(shape)
    np.testing.assert_array_equal(n_o, expected)
    assert m.birefringence(wl).shape == shape


def test_arrays_of_any_layout_and_dtype():
    m = minerals["zircon"]
    wl = np.linspace(400.0, 700.0, 12).reshape(3, 4)
    np.testing.assert_array_equal(m.n_e(wl.T), m.n_e(wl).T)  # Fortran order
    np.testing.assert_array_equal(m.n_e(wl[:, ::2]), m.n_e(wl)[:, ::2])  # strided
    np.testing.assert_array_equal(m.n_e(wl.astype(np.float32)), m.n_e(wl.astype(np.float32).astype(float)))
    np.testing.assert_array_equal(m.n_e([450, 550]), m.n_e(np.array([450.0, 550.0])))  # lists, ints
    assert media["bk7"].n(np.array([500.0, 600.0])).shape == (2,)


def test_dispersion_is_normal_in_the_visible():
    wl = np.linspace(430.0, 780.0, 50)
    for m in minerals.values():
        if isinstance(m, thinsection.BiaxialMineral):
            for n in (m.n_alpha(wl), m.n_beta(wl), m.n_gamma(wl)):
                assert np.all(np.diff(n) < 0), m.name
            continue
        assert np.all(np.diff(m.n_o(wl)) < 0), m.name
        assert np.all(np.diff(m.n_e(wl)) < 0), m.name


@pytest.mark.parametrize("bad, shown", [(float("nan"), "NaN"), (-589.3, "-589.3"), (0.0, "0"), (float("inf"), "inf")])
def test_bad_wavelength_is_value_error_naming_it(bad, shown):
    with pytest.raises(ValueError, match="wavelength") as e:
        minerals["calcite"].n_o(bad)
    assert str(e.value) == f"wavelength {shown} nm is not a positive finite number"


@pytest.mark.parametrize("bad", ["500", True, [500, "600"], None, {"nm": 500}])
def test_non_numbers_are_not_wavelengths(bad):
    """numpy would turn '500' into 500.0 and True into 1.0; the API does not."""
    with pytest.raises(ValueError, match="is not a number"):
        minerals["calcite"].n_e(bad)


def test_bad_wavelength_anywhere_in_an_array():
    wl = np.array([500.0, 550.0, np.nan, 600.0])
    with pytest.raises(ValueError, match="NaN"):
        minerals["quartz"].n_e(wl)
    with pytest.raises(ValueError, match="-3"):
        minerals["quartz"].n_e(np.array([[500.0, -3.0]]))


def test_out_of_range_is_value_error_not_extrapolation():
    with pytest.raises(ValueError, match=r"400 nm .*430-1530 nm of rutile"):
        minerals["rutile"].n_o(400.0)
    with pytest.raises(ValueError, match="390"):
        minerals["fluorapatite"].n_e(np.array([500.0, 390.0]))
    with pytest.raises(ValueError, match="800"):
        minerals["beryl"].birefringence(800.0)
    assert minerals["rutile"].n_o(430.0) > 2.6  # the range ends are valid


def test_not_a_number_is_value_error():
    with pytest.raises(ValueError, match="'abc'"):
        minerals["calcite"].n_o("abc")
    with pytest.raises(ValueError, match="wavelength"):
        minerals["calcite"].n_o([500.0, "x"])


def test_unknown_name_suggests_close_matches():
    with pytest.raises(UnknownMaterialError) as e:
        minerals["calcit"]
    assert isinstance(e.value, KeyError) and isinstance(e.value, ValueError)
    msg = str(e.value)
    assert "'calcit'" in msg and "did you mean 'calcite'" in msg
    assert not msg.startswith('"')  # not KeyError's repr()
    with pytest.raises(KeyError, match="quartz"):
        minerals["qartz"]
    with pytest.raises(ValueError, match="unknown mineral 'zzz'"):
        minerals["zzz"]
    with pytest.raises(ValueError, match="thinsection.media"):
        minerals["air"]
    with pytest.raises(ValueError, match="thinsection.minerals"):
        media["quartz"]
    with pytest.raises(KeyError):
        minerals[3]  # type: ignore[index]
    assert minerals.get("calcit") is None


def test_user_defined_mineral_from_table():
    m = Mineral.from_table("my calcite", [400.0, 500.0, 700.0], [1.68, 1.67, 1.65], [1.50, 1.49, 1.48], "my lab")
    assert m.name == "my calcite" and m.source == "my lab" and m.sign == "-"
    assert m.valid_range_nm == (400.0, 700.0)
    assert m.n_o(450.0) == pytest.approx(1.675)
    with pytest.raises(ValueError, match="750"):
        m.n_o(750.0)
    with pytest.raises(ValueError, match="greater than the previous"):
        Mineral.from_table("x", [500.0, 400.0], [1.6, 1.6], [1.5, 1.5], "t")
    with pytest.raises(ValueError):
        Mineral.from_table("x", [400.0, 500.0], [1.6], [1.5, 1.5], "t")
    oil = Medium.from_table("oil", [400.0, 700.0], [1.53, 1.51], "t")
    assert oil.n(550.0) == pytest.approx(1.52)


def test_panics_become_runtime_error():
    with pytest.raises(RuntimeError, match="internal error: boom"):
        _core._panic_for_test("boom")


def test_core_lookup_errors_are_value_errors():
    with pytest.raises(ValueError, match="unknown material 'nope'"):
        _core.lookup("nope")
    assert _core.lookup("Sapphire").name == "corundum"
    assert _core.SODIUM_D_NM == thinsection.SODIUM_D_NM == 589.3


def test_version():
    assert thinsection.__version__.count(".") == 2
