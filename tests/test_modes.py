"""Modal analysis of the monolithic car against hand calculations (docs/reference.md)."""
import math

import numpy as np
import pytest

from cosim.modes import format_modes, modal_analysis
from fmus.his_hydraulics.model import HydraulicParams, build_network
from fmus.vehicle9dof.model import VehicleParams

P = VehicleParams()
UNDAMPED = {"vehicle": {"tyre_damping": 0.0},
            "suspension_parameters": {"damping_front": 0.0, "damping_rear": 0.0}}
# HIS valves nearly open: only the (small) laminar pipe losses damp, the gas still springs
HIS_UNDAMPED = {"vehicle": {"tyre_damping": 0.0},
                "suspension_parameters": {"R_VC": 1e7, "R_VA": 1e7}}


def by_name(modes):
    return {m.name: m for m in modes}


def hz(omega_squared):
    return math.sqrt(omega_squared) / (2.0 * math.pi)


def bounce_pitch_hand(p):
    """Springs in series with the tyres at each corner, wheels quasi-static, body bounce and
    pitch coupled by the CG offset: K = 2k [[2, b - a], [b - a, a^2 + b^2]], M = diag(Ms, Iyy)."""
    k = p.spring_stiffness * p.tyre_stiffness / (p.spring_stiffness + p.tyre_stiffness)
    K = 2.0 * k * np.array([[2.0, p.b - p.a], [p.b - p.a, p.a ** 2 + p.b ** 2]])
    w2 = np.linalg.eigvals(np.linalg.solve(np.diag([p.sprung_mass, p.Iyy]), K))
    return sorted(hz(w) for w in w2.real)


def roll_hand(p, his=None, held=True):
    """Roll: per axle suspension roll stiffness (springs and bar; the HIS gas couples both
    axles) in series with the tyres, less Ms g hs, over the roll inertia. Roll axis held
    laterally: Ixx + Ms hs^2 plus the inertia the geometric load transfer of the lateral
    constraint force adds through the tyre compliance; free body (no lateral force):
    Ixx + Ms hs^2 - (Ms hs)^2 / M."""
    t = np.array([p.tf, p.tr])
    ks = 2.0 * p.spring_stiffness * t ** 2 + np.array([p.arb_front, p.arb_rear])
    kt = 2.0 * p.tyre_stiffness * t ** 2
    A = np.diag(ks + kt)        # axle balance: (Ks + Kt) d + HIS coupling = Kt phi - hra Fy
    if his is not None:
        gas = his.precharge_volume * (his.precharge_pressure / his.mean_pressure) ** (1 / his.gamma)
        A = A + 2.0 * np.outer(t, t) * (his.area_top + his.area_bottom) ** 2 \
            * his.gamma * his.mean_pressure / gas
    d = np.linalg.solve(A, kt)                       # suspension roll per unit body roll
    k_roll = kt @ (1.0 - d)
    ms_hs = p.sprung_mass * p.hs
    if held:
        length = p.a + p.b
        fy = -ms_hs * np.array([p.b / length, p.a / length])   # per unit phi''
        d_fy = np.linalg.solve(A, -p.hra * fy)
        inertia = p.Ixx + ms_hs * p.hs - (kt @ d_fy + p.hra * fy.sum())
    else:
        inertia = p.Ixx + ms_hs * p.hs - ms_hs ** 2 / p.total_mass
    return hz((k_roll - p.sprung_mass * p.gravity * p.hs) / inertia)


@pytest.fixture(scope="module")
def undamped():
    return {
        ("conventional", "locked"): by_name(modal_analysis("conventional", lateral="locked",
                                                           **UNDAMPED)),
        ("conventional", "tyres"): by_name(modal_analysis("conventional", **UNDAMPED)),
        ("his", "locked"): by_name(modal_analysis("his", lateral="locked", **HIS_UNDAMPED)),
    }


@pytest.fixture(scope="module")
def default():
    return {(s, lat): modal_analysis(s, lateral=lat) for s in ("conventional", "his")
            for lat in ("tyres", "locked")}


def test_conventional_bounce_and_pitch_match_hand_calculation(undamped):
    modes = undamped["conventional", "locked"]
    bounce, pitch = bounce_pitch_hand(P)
    assert modes["bounce"].frequency_hz == pytest.approx(bounce, rel=0.03)
    assert modes["pitch"].frequency_hz == pytest.approx(pitch, rel=0.03)
    k_ride = P.spring_stiffness * P.tyre_stiffness / (P.spring_stiffness + P.tyre_stiffness)
    simple = hz(4.0 * k_ride / P.sprung_mass)
    assert modes["bounce"].frequency_hz == pytest.approx(simple, rel=0.03)
    assert abs(modes["bounce"].damping_ratio) < 1e-6       # nothing dissipates


def test_conventional_roll_matches_hand_calculation(undamped):
    roll = undamped["conventional", "locked"]["roll"]
    assert roll.frequency_hz == pytest.approx(roll_hand(P), rel=0.03)
    assert roll.participation["roll"] > 0.95


def test_free_lateral_motion_lowers_the_roll_inertia(undamped):
    """With the tyres (cornering forces) instead of a lateral constraint, the roll axis moves
    sideways: the roll frequency lies between the held-axis and the free-body values."""
    held = undamped["conventional", "locked"]["roll"].frequency_hz
    tyres = undamped["conventional", "tyres"]["roll"].frequency_hz
    assert held * 1.05 < tyres < roll_hand(P, held=False)


def test_conventional_wheel_hop_is_spring_plus_tyre_on_the_unsprung_mass(undamped):
    hop = hz((P.spring_stiffness + P.tyre_stiffness) / P.unsprung_mass)
    modes = undamped["conventional", "tyres"]
    hops = [m for name, m in modes.items() if "hop" in name]
    assert len(hops) == 2
    for m in hops:
        assert m.frequency_hz == pytest.approx(hop, rel=0.03), m.name


def test_his_raises_roll_frequency_by_its_gas_roll_stiffness(undamped, default):
    his_roll = undamped["his", "locked"]["roll"].frequency_hz
    assert his_roll == pytest.approx(roll_hand(P, HydraulicParams()), rel=0.03)
    assert his_roll > 1.05 * undamped["conventional", "locked"]["roll"].frequency_hz
    for lateral in ("tyres", "locked"):
        conv = by_name(default["conventional", lateral])["roll"]
        his = by_name(default["his", lateral])["roll"]
        assert his.frequency_hz > 1.15 * conv.frequency_hz, lateral


def test_his_leaves_bounce_and_pitch_frequencies_unchanged(undamped):
    conv, his = undamped["conventional", "locked"], undamped["his", "locked"]
    for name in ("bounce", "pitch"):
        assert his[name].frequency_hz == pytest.approx(conv[name].frequency_hz, rel=0.03), name


def test_left_right_symmetry_decouples_bounce_from_roll(default):
    for key, modes in default.items():
        named = by_name(modes)
        bounce, roll = named["bounce"].participation, named["roll"].participation
        assert bounce["roll"] + bounce["lateral"] + bounce["yaw"] < 1e-9, key
        assert roll["bounce"] + roll["pitch"] < 1e-9, key


def test_his_mode_count_and_fluid_modes(default):
    """16 mechanical states (8 modes) plus the network's states less the two conserved oil
    inventories; the fluid modes lie far above the body and wheel modes."""
    modes = default["his", "tyres"]
    net = build_network(HydraulicParams())
    mechanical = [m for m in modes if not m.is_fluid]
    fluid = [m for m in modes if m.is_fluid]
    assert len(mechanical) == 8 and all(m.eigenvalue.imag > 0 for m in mechanical)
    count = sum(2 if m.eigenvalue.imag > 0 else 1 for m in fluid)
    assert count == net.n - 2
    assert min(m.frequency_hz for m in fluid) > 5.0 * max(m.frequency_hz for m in mechanical)
    assert all(m.damping_ratio > 0 for m in modes)             # stable
    names = {m.name for m in mechanical}
    assert {"bounce", "roll", "pitch", "warp", "lateral/yaw"} <= names


def test_format_modes_lists_both_suspensions(default):
    text = format_modes(default["conventional", "tyres"], default["his", "tyres"])
    roll = next(line for line in text.splitlines() if line.startswith("roll"))
    values = [float(v) for v in roll.split()[1:]]
    conv = by_name(default["conventional", "tyres"])["roll"]
    his = by_name(default["his", "tyres"])["roll"]
    assert values == pytest.approx([conv.frequency_hz, conv.damping_ratio, his.frequency_hz,
                                    his.damping_ratio], abs=1e-3)
    assert "HIS fluid modes" in text


def test_bad_input_is_one_clear_error():
    with pytest.raises(ValueError, match="lateral = 'free' is not one of tyres, locked"):
        modal_analysis("conventional", lateral="free")
    with pytest.raises(ValueError, match="suspension = 'air' is not one of"):
        modal_analysis("air")
