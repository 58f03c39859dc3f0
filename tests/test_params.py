"""VehicleParams: the hand-checked numbers of model.md and validation of every field."""

import math

import pytest

from supercav_ctrl import VehicleParams


def rel(a, b):
    return abs(a - b) / abs(b)


# model.md, "Numbers an implementation must reproduce" (given to 6 significant figures)
MODEL_MD = {
    "mass": 22.7005,
    "Iyy": 3.95605,
    "Lc": 1.09286,
    "Le": 0.70714,
    "C1": 2722.45,
    "C2": 1361.23,
    "Cp": 8.10732,
    "K1": 0.544932,
    "K2": 0.889795,
    "Rc": 0.0901755,
    "Rc_dot": -3.29655,
    "planing_onset_speed": 1.64064,
}


@pytest.mark.parametrize("name,value", sorted(MODEL_MD.items()))
def test_derived_quantities_match_model_md(name, value):
    # 5 significant figures at least: the table gives 6, so 1e-5 relative.
    assert rel(getattr(VehicleParams(), name), value) < 1e-5


def test_defaults_are_table_2_with_corrected_length():
    p = VehicleParams()
    assert (p.Cx0, p.g, p.L, p.m, p.n, p.Rn, p.R, p.V, p.sigma, p.rho) == (
        0.82, 9.81, 1.8, 2.0, 0.5, 0.0191, 0.0508, 75.0, 0.03, 1000.0)


def test_mass_and_inertia_from_geometry_by_hand():
    p = VehicleParams()
    # cone over L/3 + cylinder over 2L/3: volume pi R^2 L (1/9 + 2/3) = 7/9 pi R^2 L
    vol = math.pi * p.R**2 * p.L / 9 + math.pi * p.R**2 * 2 * p.L / 3
    assert rel(p.mass, p.m * p.rho * vol) < 1e-14
    # 1891/45360 = 133/405 - 7/9 (17/28)^2  (parallel-axis shift to the CG)
    assert rel(1891 / 45360, 133 / 405 - 7 / 9 * (17 / 28) ** 2) < 1e-14
    assert rel(p.Lc + p.Le, p.L) < 1e-15
    assert p.Iyy_printed > p.Iyy  # the paper's 1933/45360


def test_paper_length_gives_the_wrong_mass():
    p = VehicleParams(L=1.18)
    assert abs(p.mass - 14.9) < 0.05
    assert abs(p.K1 - 0.013) < 0.001


def test_frozen_and_replace_revalidates():
    p = VehicleParams()
    with pytest.raises(AttributeError):
        p.L = 2.0
    assert p.replace(m=2.2).mass == pytest.approx(1.1 * p.mass)
    with pytest.raises(ValueError, match="VehicleParams.V"):
        p.replace(V=0.0)


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("L", -1.0, r"VehicleParams\.L = -1\.0 .*> 0 m"),
        ("L", 0.0, r"VehicleParams\.L = 0\.0"),
        ("rho", 0.0, r"VehicleParams\.rho = 0\.0 .*> 0 kg/m\^3"),
        ("rho", -1000.0, r"VehicleParams\.rho"),
        ("V", -75.0, r"VehicleParams\.V = -75\.0 .*> 0 m/s"),
        ("R", -0.05, r"VehicleParams\.R "),
        ("Rn", 0.0, r"VehicleParams\.Rn"),
        ("m", 0.0, r"VehicleParams\.m "),
        ("sigma", 0.0, r"VehicleParams\.sigma"),
        ("sigma", 0.3, r"VehicleParams\.sigma = 0\.3 .*0 < sigma < 0\.285714"),
        ("g", -9.81, r"VehicleParams\.g .*>= 0"),
        ("L", 1.0, r"VehicleParams\.L = 1\.0 .*K1 > 0"),
        ("R", 0.1, r"VehicleParams\.R = 0\.1 .*cavity radius"),
        ("R", 0.01, r"VehicleParams\.R = 0\.01 .*cavitator radius"),
        ("L", float("nan"), r"not finite"),
        ("V", float("inf"), r"not finite"),
    ],
)
def test_bad_parameters_name_field_value_and_range(field, value, match):
    with pytest.raises(ValueError, match=match):
        VehicleParams(**{field: value})


def test_non_numeric_parameter_is_a_type_error():
    with pytest.raises(TypeError, match="VehicleParams.L"):
        VehicleParams(L="1.8")


def test_table_has_units_for_every_row():
    rows = VehicleParams().table()
    assert {r[0] for r in rows} >= set(MODEL_MD) | {"Cx0", "sigma"}
    assert all(r[2] for r in rows)


def test_every_field_is_checked_and_listed_in_order():
    """The range check and the table both walk the parameters' declaration: it must name
    every field, in field order (a field left out would go unchecked)."""
    import dataclasses

    names = [f.name for f in dataclasses.fields(VehicleParams)]
    assert [r[0] for r in VehicleParams().table()][:len(names)] == names
    for name in names:
        with pytest.raises(ValueError, match=f"VehicleParams.{name}"):
            VehicleParams(**{name: -1.0})
