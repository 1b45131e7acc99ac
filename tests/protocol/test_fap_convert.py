"""The ten parameters <-> MPEG-4 FAPs: units, signs, sources and round trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inkface.protocol import NEUTRAL, ProtocolError, dequantise, param_index, quantise
from inkface.protocol._fap import (
    AU,
    DEFAULT_CALIBRATION,
    FAP_COUNT,
    FAP_NAMES,
    FAP_UNITS,
    NEUTRAL_ON_GRID,
    PARAMETER_FAPS,
    FaceCalibration,
    fap_number,
    faps_from_parameters,
    parameters_from_faps,
)

N = NEUTRAL_ON_GRID  # the default calibration's neutral face (NEUTRAL on the code grid)
codes_strategy = st.lists(st.integers(0, 255), min_size=10, max_size=10)


def _faps(**changes: float) -> dict[int, int]:
    """FAP values (number -> value) of the neutral face with some parameters changed."""
    params = N.copy()
    for name, value in changes.items():
        params[param_index(name)] = value
    values, mask = faps_from_parameters(params)
    return {n: int(values[n - 1]) for n in PARAMETER_FAPS if mask[n - 1]}


def test_table_matches_the_standard_numbering() -> None:
    assert len(FAP_NAMES) == len(FAP_UNITS) == FAP_COUNT == 68
    assert fap_number("open_jaw") == 3
    assert fap_number("close_t_l_eyelid") == 19
    assert fap_number("raise_l_i_eyebrow") == 31
    assert fap_number("head_roll") == 50
    assert fap_number("raise_r_cornerlip_o") == 60
    assert fap_number("pull_r_ear") == 68
    assert FAP_UNITS[19 - 1] == "IRISD" and FAP_UNITS[31 - 1] == "ENS"
    assert FAP_UNITS[6 - 1] == "MW" and FAP_UNITS[51 - 1] == "MNS" and FAP_UNITS[50 - 1] == "AU"
    with pytest.raises(ProtocolError, match="unknown FAP name 'wiggle_nose'"):
        fap_number("wiggle_nose")


def test_neutral_face_is_all_zero() -> None:
    assert np.abs(N - NEUTRAL).max() < 0.005  # within half a code step of NEUTRAL
    values, mask = faps_from_parameters(N)
    assert mask.sum() == len(PARAMETER_FAPS)
    assert not values.any()
    assert (quantise(parameters_from_faps(values, mask)) == quantise(NEUTRAL)).all()
    zero = parameters_from_faps(np.zeros(68), np.zeros(68, bool))
    assert (quantise(zero) == quantise(NEUTRAL)).all()


def test_default_calibration_units() -> None:
    c = DEFAULT_CALIBRATION
    assert c.es0 == 1.0
    assert c.irisd0 == pytest.approx(0.11, abs=0.001) and c.mw0 == pytest.approx(0.82, abs=0.004)
    assert c.fapu("ES") == pytest.approx(1 / 1024)
    assert c.fapu("MNS") == pytest.approx(c.mns0 / 1024)
    assert c.fapu("AU") == AU == 1e-5
    with pytest.raises(ProtocolError, match="unknown FAP unit 'MM'"):
        c.fapu("MM")


def test_eyelid_closing_is_positive_and_split_between_lids() -> None:
    faps = _faps(eyelid_left=0.0)  # left eye shut: closes by IRISD0 = 1024 units
    assert faps[19] + faps[21] == 1024
    assert faps[19] == 819 and faps[21] == 205  # upper lid does 80 %
    assert faps[20] == faps[22] == 0  # the right eye did not move


def test_brow_raise_is_positive_on_all_three_points() -> None:
    faps = _faps(brow_right=N[6] + 0.063)  # 0.1 ENS0 up
    assert faps[32] == faps[34] == faps[36] == round(0.063 / DEFAULT_CALIBRATION.fapu("ENS"))
    assert faps[32] > 0 and faps[31] == 0


def test_mouth_signs() -> None:
    wide = _faps(mouth_width=N[7] + 0.1)
    assert wide[6] == wide[7] == wide[53] == wide[54] > 0  # both corners move outwards
    open_ = _faps(lip_lower=N[9] + 0.2, lip_upper=N[8] + 0.05)
    assert open_[52] < 0 and open_[5] < 0  # raise_b_midlip: lower lip goes down
    assert open_[3] == -open_[52] > 0  # the jaw follows the lower lip
    assert open_[51] < 0 and open_[4] < 0  # lower_t_midlip: upper lip goes up
    pressed = _faps(lip_lower=0.10)
    assert pressed[52] > 0 and pressed[3] == 0  # open_jaw is unidirectional


def test_roll_sign_and_translation_proxy() -> None:
    assert _faps(angle=N[2] + 0.1)[50] == round(0.1 / AU)  # CCW as seen = head tilts to its right
    moved = _faps(pupil_x=N[0] + 0.1, pupil_y=N[1] - 0.05)
    assert moved[49] > 0  # towards the viewer's right = the subject's left = head yaw left
    assert moved[48] < 0  # up in the frame = head pitch up (positive is down)


def test_foreign_sources_outer_first_then_inner_then_jaw() -> None:
    values = np.zeros(68, np.int64)
    mask = np.zeros(68, bool)

    def with_(**faps: int) -> np.ndarray:
        v, m = values.copy(), mask.copy()
        for key, value in faps.items():
            v[int(key[1:]) - 1] = value
            m[int(key[1:]) - 1] = True
        return parameters_from_faps(v, m)

    mns = DEFAULT_CALIBRATION.fapu("MNS")
    lower = param_index("lip_lower")
    assert with_(f3=300)[lower] == pytest.approx(N[9] + 300 * mns)  # jaw only: lower lip follows
    assert with_(f3=300, f5=-100)[lower] == pytest.approx(N[9] + 100 * mns)  # lip FAP wins
    assert with_(f5=-100, f52=-200)[lower] == pytest.approx(N[9] + 200 * mns)  # outer wins
    smile = with_(f59=150, f60=150)  # corners up: lips sit lower relative to the corners
    assert smile[lower] == pytest.approx(N[9] + 150 * mns)
    assert smile[param_index("lip_upper")] == pytest.approx(N[8] - 150 * mns)
    brows = with_(f31=100, f35=50)  # mean of the masked points of one brow
    assert brows[param_index("brow_left")] == pytest.approx(
        N[5] + 75 * DEFAULT_CALIBRATION.fapu("ENS")
    )
    assert brows[param_index("brow_right")] == pytest.approx(N[6])


@settings(max_examples=300, deadline=None)
@given(codes_strategy)
def test_round_trip_is_exact_on_codes(codes: list[int]) -> None:
    array = np.array(codes, np.uint8)
    values, mask = faps_from_parameters(dequantise(array))
    assert (quantise(parameters_from_faps(values, mask)) == array).all()


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.integers(0, 255), min_size=10, max_size=10),
    st.lists(st.integers(0, 255), min_size=10, max_size=10),
)
def test_round_trip_with_a_tracked_neutral(neutral_codes: list[int], codes: list[int]) -> None:
    neutral = dequantise(np.array(neutral_codes, np.uint8))
    neutral[[3, 4, 7]] = np.maximum(neutral[[3, 4, 7]], 0.02)  # a face with open eyes and a mouth
    calibration = FaceCalibration.from_neutral(neutral)
    params = dequantise(np.array(codes, np.uint8))
    values, mask = faps_from_parameters(params, calibration)
    back = parameters_from_faps(values, mask, calibration)
    units = np.array([calibration.fapu(u) for u in ("MW", "MNS")])
    assert np.abs(back - params).max() <= max(units.max(), 1e-4)  # within one FAP step
    assert (np.abs(quantise(back).astype(int) - np.array(codes)) <= 1).all()


def test_vectorised_over_frames() -> None:
    params = np.tile(NEUTRAL, (5, 1))
    params[:, 9] = np.linspace(0.0, 0.8, 5)
    values, mask = faps_from_parameters(params)
    assert values.shape == mask.shape == (5, 68)
    assert np.allclose(parameters_from_faps(values, mask), params, atol=1e-3)


def test_calibration_validation_and_metadata() -> None:
    with pytest.raises(
        ProtocolError, match=r"calibration irisd0 is 0.0, it must be a finite number > 0"
    ):
        FaceCalibration.from_neutral(np.where(np.arange(10) < 5, 0.0, NEUTRAL))
    with pytest.raises(ProtocolError, match=r"calibration neutral has shape \(3,\)"):
        FaceCalibration.from_neutral([1, 2, 3])
    with pytest.raises(ProtocolError, match="NaN"):
        faps_from_parameters(np.full(10, np.nan))
    custom = FaceCalibration.from_neutral(NEUTRAL * 1.1, mns0=0.4, ipd_width=0.2)
    assert FaceCalibration.from_metadata(custom.to_metadata()) == custom
    with pytest.raises(ProtocolError, match="calibration metadata is malformed"):
        FaceCalibration.from_metadata({"neutral": [0.0] * 10})


def test_every_code_of_every_parameter_survives_the_conversion() -> None:
    """Exhaustive per parameter (each drives its own FAPs), all 256 codes, whole frames."""
    for index in range(10):
        codes = np.tile(quantise(N), (256, 1))
        codes[:, index] = np.arange(256)
        values, mask = faps_from_parameters(dequantise(codes))
        assert (quantise(parameters_from_faps(values, mask)) == codes).all(), index
