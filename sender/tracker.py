"""The sender's colour-based face tracker (paper Section 2), self-initialising.

``FaceTracker(config, profile).update(frame_bgr) -> Measurement`` is a pure object: no
clock, no IO, no threads; it keeps its state between calls. Per frame it tracks

* the pupils (colour classifier + correlation with the stored eye picture),
* the eyelids (luminance threshold above and below each pupil),
* the eyebrows (1-D match of the stored brow cross-section above each pupil),
* the mouth (lip-colour classifier, morphology, largest 4-connected blob, radial
  spanning polygon),

in small face-aligned patches, and turns the feature points into the ten protocol
parameters through ``protocol.parameters_from_geometry``.

Initialisation is automatic: OpenCV Haar cascades find the face and eyes, the iris
detector places the pupils, the line between the lips locates the mouth, and the skin
and lip colour models, eye templates and brow cross-sections are learnt from that face;
during the next ``learn_frames`` tracked frames the eye templates are averaged. Haar
runs only then, plus one small-region re-check near the face every ``verify_every``
frames. Mistracking is detected (a pupil pair whose distance or roll jumps, implausible
geometry, a lost mouth, no skin where the face should be, eyes that stay unmatched, a
failed Haar re-check): a slipped pupil follows the other one, a lost pupil is searched
again with the iris detector, a lost mouth is held for a few frames and searched again
at the line between the lips, and a lost face sends the tracker back to searching; while
searching it runs the face detector on every ``detect_every``-th frame, so a face that
comes back is tracked again on the first frame the detector sees it.

Blinks (``Measurement.eyes_closed``): no pupil seen (the previous pupil is kept, as in the
paper), or the eye looks much less open than it usually does (template score, iris
response and lid distance against their medians over the eye's recent open frames).

This file knows the state machine and the outputs; the parts live in
``sender/_track_*.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Final, cast

import cv2
import numpy as np
import numpy.typing as npt

from inkface.protocol import PARAM_COUNT, FaceGeometry, parameters_from_geometry
from inkface.sender._track_colour import Gaussian
from inkface.sender._track_detect import (
    PUPIL_LEFT_IN_BOX,
    PUPIL_RIGHT_IN_BOX,
    Detector,
    FaceBox,
)
from inkface.sender._track_eyes import (
    EyeModel,
    EyeResult,
    adapt_model,
    learn_eye,
    reacquire_eye,
    refine_model,
    track_eye,
)
from inkface.sender._track_mouth import (
    MouthModel,
    MouthResult,
    learn_mouth,
    learn_skin,
    skin_fraction,
    track_mouth,
)
from inkface.sender._track_util import FaceAxes, FloatArray
from inkface.sender.profile import Profile

__all__ = ["FEATURE_COLUMNS", "Features", "FaceTracker", "Measurement", "TrackerConfig"]


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """Tracker settings. Sizes are in units of the inter-pupil distance (IPD) unless a
    field says pixels, so they hold for any face size.

    detect_width: frames are scaled to at most this many pixels (longer side) for the
        Haar face detector.
    min_face: smallest face the detector looks for, source-frame pixels (a face this wide
        has an IPD of about 0.37 * min_face).
    detect_every: while no face is tracked, run the detector on every n-th frame.
    verify_every: while tracking, re-check the face with the detector near its current
        place every n frames (0: never); a detection that disagrees with the tracked
        pupils re-initialises there.
    learn_frames: tracked frames after (re)initialisation whose eye pictures are averaged
        into the templates.
    closed_below: template correlation (-1..1) under which an eye counts as unmatched
        (closed, or lost) and its pupil is kept from the previous frame.
    closed_darkness: an eye whose pupil is less dark below its lids than this fraction
        of the open eye's counts as closed (a lash line is not as dark as a pupil), and
        its pupil is kept from the previous frame too.
    closed_openness: an eye that looks less open than this fraction of its usual look
        (template match, iris response and lid distance against their recent medians)
        counts as closed in ``Measurement.eyes_closed``.
    eye_search: how far from its previous place a pupil is searched, IPD.
    max_roll: largest head roll accepted, radians.
    max_scale_step, max_roll_step: largest change of the inter-pupil distance (fraction)
        and of the roll (radians) from one frame to the next; beyond them the eye that
        moved more is taken to have slipped and follows the other one instead.
    lost_after: consecutive implausible frames after which the face counts as lost.
    min_skin: smallest fraction of skin-coloured pixels on the cheeks and nose, relative
        to the fraction at initialisation, for the face to count as present.
    colour_adapt: per-frame rate at which lip and skin models follow the current frame.
    max_unmatched: consecutive frames with both eyes unmatched after which the tracker
        re-initialises (a template learnt from a bad frame heals itself this way).
    mouth_hold: frames for which a lost mouth is held where it last was on the face
        (while the lips are searched for again) before frames count as untracked.
    reacquire_after: frames after which an unseen pupil is searched for again with the
        iris detector (not the template) around where it should be.
    """

    detect_width: int = 400
    min_face: int = 48
    detect_every: int = 1
    verify_every: int = 30
    learn_frames: int = 10
    closed_below: float = 0.55
    closed_darkness: float = 0.55
    closed_openness: float = 0.82
    eye_search: float = 0.3
    max_roll: float = 0.8
    max_scale_step: float = 0.08
    max_roll_step: float = 0.12
    lost_after: int = 4
    min_skin: float = 0.4
    colour_adapt: float = 0.005
    max_unmatched: int = 60
    mouth_hold: int = 5
    reacquire_after: int = 5

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, int | float) and value < 0:
                raise ValueError(f"TrackerConfig.{f.name} must not be negative, got {value}")
        if self.detect_every < 1:
            raise ValueError("TrackerConfig.detect_every must be at least 1")


FEATURE_COLUMNS: Final = (
    "frame",
    "tracked",
    "pupil_left_x",
    "pupil_left_y",
    "pupil_right_x",
    "pupil_right_y",
    "eyelid_left_top_y",
    "eyelid_left_bottom_y",
    "eyelid_right_top_y",
    "eyelid_right_bottom_y",
    "brow_left_y",
    "brow_right_y",
    "mouth_left_x",
    "mouth_left_y",
    "mouth_right_x",
    "mouth_right_y",
    "lip_upper_y",
    "lip_lower_y",
)


@dataclass(frozen=True, slots=True, eq=False)
class Features:
    """Tracked feature points, (x, y) source-frame pixels each. "left"/"right" are the
    subject's own sides (left = the viewer's right in a frontal, unmirrored image)."""

    pupil_left: FloatArray
    pupil_right: FloatArray
    eyelid_left_top: FloatArray
    eyelid_left_bottom: FloatArray
    eyelid_right_top: FloatArray
    eyelid_right_bottom: FloatArray
    brow_left: FloatArray
    brow_right: FloatArray
    mouth_left: FloatArray
    mouth_right: FloatArray
    lip_upper: FloatArray
    lip_lower: FloatArray

    def row(self) -> list[float]:
        """The values of the CSV columns after ``frame`` and ``tracked``, in order."""
        return [
            *self.pupil_left,
            *self.pupil_right,
            self.eyelid_left_top[1],
            self.eyelid_left_bottom[1],
            self.eyelid_right_top[1],
            self.eyelid_right_bottom[1],
            self.brow_left[1],
            self.brow_right[1],
            *self.mouth_left,
            *self.mouth_right,
            self.lip_upper[1],
            self.lip_lower[1],
        ]

    def geometry(self) -> FaceGeometry:
        return FaceGeometry(
            pupil_left=self.pupil_left,
            pupil_right=self.pupil_right,
            lid_left=(self.eyelid_left_top, self.eyelid_left_bottom),
            lid_right=(self.eyelid_right_top, self.eyelid_right_bottom),
            brow_left=self.brow_left,
            brow_right=self.brow_right,
            corner_left=self.mouth_left,
            corner_right=self.mouth_right,
            lip_upper=self.lip_upper,
            lip_lower=self.lip_lower,
        )


_NAN10 = np.full(PARAM_COUNT, np.nan)
_NAN10.setflags(write=False)


@dataclass(frozen=True, slots=True, eq=False)
class Measurement:
    """One frame's result.

    tracked: a face was tracked in this frame.
    parameters: (10,) physical parameters, normalised by the profile when the tracker
        has one (``Profile.normalise``), else equal to ``raw_parameters``; NaN when not
        tracked.
    raw_parameters: (10,) physical parameters as measured, never normalised.
    features: the pixel feature points (the ``--measurements`` CSV), None when not tracked.
    eyes_closed: (left, right) the eye is closed (blink) in this frame.
    state: "searching" (no face), "learning" (just initialised), "tracking".
    mouth_polygon: (n, 2) the lip polygon in frame pixels, for drawing; None when not tracked.
    scores: (left eye, right eye, mouth area in IPD^2) diagnostics.
    diagnostics: more numbers for debugging and benchmarks (names may change).
    """

    tracked: bool
    parameters: FloatArray
    raw_parameters: FloatArray
    features: Features | None
    eyes_closed: tuple[bool, bool]
    state: str
    mouth_polygon: FloatArray | None = None
    scores: tuple[float, float, float] = (0.0, 0.0, 0.0)
    diagnostics: dict[str, float] = field(default_factory=dict)


_SEARCHING, _LEARNING, _TRACKING = "searching", "learning", "tracking"


def _to_local(mouth: MouthResult, axes: FaceAxes) -> MouthResult:
    """The mouth in face-frame coordinates (IPD units from the pupil midpoint)."""
    points = axes.local(
        np.array([mouth.corner_left, mouth.corner_right, mouth.lip_upper, mouth.lip_lower])
    )
    return MouthResult(
        points[0],
        points[1],
        points[2],
        points[3],
        axes.local(mouth.polygon),
        mouth.centre,
        mouth.area,
        mouth.width,
    )


def _from_local(local: MouthResult, axes: FaceAxes) -> MouthResult:
    def frame(p: FloatArray) -> FloatArray:
        return np.asarray(
            axes.origin + axes.scale * (p[..., :1] * axes.across + p[..., 1:] * axes.down)
        )

    return MouthResult(
        frame(local.corner_left),
        frame(local.corner_right),
        frame(local.lip_upper),
        frame(local.lip_lower),
        frame(local.polygon),
        local.centre,
        local.area,
        local.width,
    )


@dataclass(slots=True)
class _Face:
    """Everything learnt about the face being tracked."""

    eye_left: EyeModel
    eye_right: EyeModel
    mouth: MouthModel
    skin: Gaussian  # cheeks, YCrCb: is the face still there?
    skin_ref: float
    pupil_left: FloatArray
    pupil_right: FloatArray
    scale: float  # smoothed IPD, px
    mouth_local: MouthResult | None = None  # last mouth found, face-frame coordinates
    mouth_missing: int = 0
    learnt: int = 0
    bad: int = 0
    unmatched: int = 0
    lost_left: int = 0  # consecutive frames the pupil was not seen
    lost_right: int = 0
    verify_fail: int = 0


class FaceTracker:
    """The tracker. ``update(frame)`` once per frame, in order; see the module docstring."""

    def __init__(self, config: TrackerConfig | None = None, profile: Profile | None = None) -> None:
        self.config = config or TrackerConfig()
        self.profile = profile
        self._detector = Detector(self.config.detect_width, self.config.min_face)
        self._face: _Face | None = None
        self._frames = 0
        self._since_detect = 0
        self._last_centre: FloatArray | None = None

    @property
    def state(self) -> str:
        if self._face is None:
            return _SEARCHING
        return _LEARNING if self._face.learnt < self.config.learn_frames else _TRACKING

    def reset(self) -> None:
        """Forget the face (the next frame starts a new search)."""
        self._face = None
        self._since_detect = 0

    # -- the frame loop --------------------------------------------------------------

    def update(self, frame: npt.NDArray[np.uint8]) -> Measurement:
        """Track one BGR uint8 frame (H, W, 3); grey (H, W) frames are accepted too."""
        image = np.asarray(frame)
        if image.ndim == 2:
            image = cast(npt.NDArray[np.uint8], cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"frame must be BGR uint8 (H, W, 3), got {image.dtype} {image.shape}")
        self._frames += 1
        if self._face is None:
            due = self._since_detect % self.config.detect_every == 0
            self._since_detect += 1
            if not due or not self._initialise(image):
                return self._untracked()
        measurement = self._track(image)
        return measurement

    def _untracked(self) -> Measurement:
        return Measurement(False, _NAN10, _NAN10, None, (False, False), self.state)

    # -- initialisation --------------------------------------------------------------

    def _initialise(self, frame: npt.NDArray[np.uint8], boxes: list[FaceBox] | None = None) -> bool:
        grey = cast(npt.NDArray[np.uint8], cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
        if boxes is None:
            boxes = self._detector.faces(grey, near=self._last_centre)
        for box in boxes[:3]:
            face = self._learn(frame, grey, box)
            if face is not None:
                self._face = face
                self._since_detect = 0
                return True
        return False

    def _learn(
        self, frame: npt.NDArray[np.uint8], grey: npt.NDArray[np.uint8], box: FaceBox
    ) -> _Face | None:
        priors = self._detector.eyes(grey, box)
        candidates = [priors] if priors is not None else []
        candidates.append((box.point(*PUPIL_RIGHT_IN_BOX), box.point(*PUPIL_LEFT_IN_BOX)))
        for right0, left0 in candidates:
            axes0 = FaceAxes.from_pupils(right0, left0)
            if not 0.25 * box.w <= axes0.scale <= 0.55 * box.w:
                continue
            learnt_right = learn_eye(frame, right0, axes0)
            learnt_left = learn_eye(frame, left0, axes0)
            if learnt_right is None or learnt_left is None:
                continue
            (model_right, pupil_right), (model_left, pupil_left) = learnt_right, learnt_left
            axes = FaceAxes.from_pupils(pupil_right, pupil_left)
            if (
                not 0.25 * box.w <= axes.scale <= 0.55 * box.w
                or abs(axes.angle) > self.config.max_roll
            ):
                continue
            skin = learn_skin(frame, axes)
            if skin is None:
                continue
            mouth = learn_mouth(frame, axes)
            if mouth is None:
                continue
            skin_ref = skin_fraction(frame, axes, skin)
            if skin_ref < 0.3:
                continue
            if self.profile is not None:
                model_left.open_ref = max(self.profile.eye_open[0], 0.05)
                model_right.open_ref = max(self.profile.eye_open[1], 0.05)
            return _Face(
                model_left, model_right, mouth, skin, skin_ref, pupil_left, pupil_right, axes.scale
            )
        return None

    # -- tracking ----------------------------------------------------------------------

    def _track(self, frame: npt.NDArray[np.uint8]) -> Measurement:
        face = self._face
        assert face is not None
        cfg = self.config
        predicted = FaceAxes.from_pupils(face.pupil_right, face.pupil_left)
        axes_pred = FaceAxes(predicted.origin, predicted.across, predicted.down, face.scale)
        right = track_eye(
            frame,
            face.pupil_right,
            axes_pred,
            face.eye_right,
            cfg.closed_below,
            cfg.eye_search,
            cfg.closed_darkness,
        )
        left = track_eye(
            frame,
            face.pupil_left,
            axes_pred,
            face.eye_left,
            cfg.closed_below,
            cfg.eye_search,
            cfg.closed_darkness,
        )
        pupil_right, pupil_left = right.pupil, left.pupil
        if left.found and right.found:
            # Both matched, but the pair must still look like the same face: the
            # inter-pupil distance changes slowly and the head does not roll 10 degrees
            # in a frame. If not, the eye that moved more is the one that slipped (onto a
            # lash line, an eyebrow, a glasses rim): it counts as not found.
            pair = FaceAxes.from_pupils(right.pupil, left.pupil)
            if (
                abs(pair.scale / face.scale - 1.0) > cfg.max_scale_step
                or abs(pair.angle - predicted.angle) > cfg.max_roll_step
            ):
                if np.hypot(*(left.pupil - face.pupil_left)) > np.hypot(
                    *(right.pupil - face.pupil_right)
                ):
                    left = replace(left, found=False)
                else:
                    right = replace(right, found=False)
        face.lost_left = 0 if left.found else face.lost_left + 1
        face.lost_right = 0 if right.found else face.lost_right + 1
        if max(face.lost_left, face.lost_right) >= cfg.reacquire_after:
            found_left, found_right = self._reacquire(frame, axes_pred, left, right)
            if found_left is not None:
                left = replace(left, pupil=found_left, found=True)
                face.lost_left = 0
            if found_right is not None:
                right = replace(right, pupil=found_right, found=True)
                face.lost_right = 0
        # A closed (unmatched) eye moves with the open one.
        if right.found and not left.found:
            pupil_left = face.pupil_left + (right.pupil - face.pupil_right)
        elif left.found and not right.found:
            pupil_right = face.pupil_right + (left.pupil - face.pupil_left)
        elif not left.found and not right.found:
            pupil_right, pupil_left = face.pupil_right, face.pupil_left
        axes = FaceAxes.from_pupils(pupil_right, pupil_left)
        plausible = (
            0.75 * face.scale <= axes.scale <= 1.33 * face.scale
            and abs(axes.angle) <= cfg.max_roll
            and abs(axes.angle - predicted.angle) <= 0.3
        )
        mouth: MouthResult | None = None
        if plausible:
            # Colour models follow the light every 4th frame (they change slowly; fitting
            # them is the costliest step of a frame).
            adapt = 4 * cfg.colour_adapt if face.learnt >= 2 and face.learnt % 4 == 0 else 0.0
            mouth = track_mouth(frame, axes, face.mouth, adapt)
            if mouth is not None and not (
                0.6 <= mouth.centre[1] <= 1.9 and 0.3 <= mouth.width <= 1.8
            ):
                mouth = None
            if mouth is not None:
                face.mouth_missing = 0
                face.mouth_local = _to_local(mouth, axes)
            elif face.mouth_local is not None and face.mouth_missing < cfg.mouth_hold:
                # Lips lost for a moment (a hand, motion blur): hold them where they
                # were on the face.
                face.mouth_missing += 1
                mouth = _from_local(face.mouth_local, axes)
            plausible = mouth is not None
        present = (
            skin_fraction(frame, axes if plausible else axes_pred, face.skin)
            >= cfg.min_skin * face.skin_ref
        )
        face.unmatched = 0 if (left.found or right.found) else face.unmatched + 1
        if not present:
            face.bad = cfg.lost_after
        elif not plausible:
            face.bad += 1
        else:
            face.bad = 0
        if face.bad >= cfg.lost_after or face.unmatched > cfg.max_unmatched:
            self._lose()
            return self._untracked()
        if not plausible or mouth is None:
            return Measurement(False, _NAN10, _NAN10, None, (False, False), self.state)
        # Commit the frame.
        face.pupil_right, face.pupil_left = pupil_right, pupil_left
        face.scale = 0.9 * face.scale + 0.1 * axes.scale
        self._last_centre = axes.origin
        learning = face.learnt < cfg.learn_frames
        for model, result in ((face.eye_left, left), (face.eye_right, right)):
            if learning:
                refine_model(model, frame, result, axes, 0.0)
            adapt_model(model, result, 0.2 if learning else 0.02)
        face.learnt += 1
        due = cfg.verify_every and face.learnt % cfg.verify_every == 0
        if due and not self._verify(frame, axes):
            return self._untracked()
        return self._measurement(frame, axes, left, right, pupil_left, pupil_right, mouth)

    def _measurement(
        self,
        frame: npt.NDArray[np.uint8],
        axes: FaceAxes,
        left: EyeResult,
        right: EyeResult,
        pupil_left: FloatArray,
        pupil_right: FloatArray,
        mouth: MouthResult,
    ) -> Measurement:
        face = self._face
        assert face is not None
        features = Features(
            pupil_left=pupil_left,
            pupil_right=pupil_right,
            eyelid_left_top=left.lid_top + (pupil_left - left.pupil),
            eyelid_left_bottom=left.lid_bottom + (pupil_left - left.pupil),
            eyelid_right_top=right.lid_top + (pupil_right - right.pupil),
            eyelid_right_bottom=right.lid_bottom + (pupil_right - right.pupil),
            brow_left=left.brow + (pupil_left - left.pupil),
            brow_right=right.brow + (pupil_right - right.pupil),
            mouth_left=mouth.corner_left,
            mouth_right=mouth.corner_right,
            lip_upper=mouth.lip_upper,
            lip_lower=mouth.lip_lower,
        )
        height, width = frame.shape[:2]
        raw = parameters_from_geometry(features.geometry(), (width, height))
        raw.setflags(write=False)
        params = raw if self.profile is None else self.profile.normalise(raw)
        if params is not raw:
            params.setflags(write=False)
        closed = (self._closed(left, face.eye_left), self._closed(right, face.eye_right))
        diagnostics = {
            "darkness_left": left.darkness,
            "darkness_right": right.darkness,
            "opening_left": left.opening,
            "opening_right": right.opening,
            "open_ref_left": face.eye_left.open_ref,
            "open_ref_right": face.eye_right.open_ref,
            "brow_score_left": left.brow_score,
            "brow_score_right": right.brow_score,
            "score_ref_left": face.eye_left.score_ref,
            "score_ref_right": face.eye_right.score_ref,
            "iris_left": left.iris / max(face.eye_left.iris_ref, 1.0),
            "iris_right": right.iris / max(face.eye_right.iris_ref, 1.0),
            "openness_left": face.eye_left.openness(left),
            "openness_right": face.eye_right.openness(right),
        }
        return Measurement(
            True,
            params,
            raw,
            features,
            closed,
            self.state,
            mouth.polygon,
            (left.score, right.score, mouth.area),
            diagnostics,
        )

    def _reacquire(
        self, frame: npt.NDArray[np.uint8], axes: FaceAxes, left: EyeResult, right: EyeResult
    ) -> tuple[FloatArray | None, FloatArray | None]:
        """Search again, with the iris detector, for pupils unseen for a while (a long
        blink, a glance far off): where the other (seen) pupil says they should be, else
        where they were. A find must keep the inter-pupil distance."""
        face = self._face
        assert face is not None
        cfg = self.config
        offset = face.pupil_left - face.pupil_right
        found_left = found_right = None
        if face.lost_left >= cfg.reacquire_after:
            expected = right.pupil + offset if right.found else face.pupil_left
            found_left = reacquire_eye(frame, expected, axes, face.eye_left)
        if face.lost_right >= cfg.reacquire_after:
            expected = left.pupil - offset if left.found else face.pupil_right
            found_right = reacquire_eye(frame, expected, axes, face.eye_right)
        new_left = found_left if found_left is not None else left.pupil
        new_right = found_right if found_right is not None else right.pupil
        if found_left is not None or found_right is not None:
            scale = float(np.hypot(*(new_left - new_right)))
            if abs(scale / face.scale - 1.0) > 0.15:
                return None, None
        return found_left, found_right

    def _closed(self, result: EyeResult, model: EyeModel) -> bool:
        """Blink: no pupil seen, or the eye looks much less open than it usually does
        (``EyeModel.openness``: template match, iris, lid distance)."""
        return not result.found or model.openness(result) < self.config.closed_openness

    def _lose(self) -> None:
        if self._face is not None:
            self._last_centre = (self._face.pupil_left + self._face.pupil_right) / 2
        self._face = None
        self._since_detect = 0

    def _verify(self, frame: npt.NDArray[np.uint8], axes: FaceAxes) -> bool:
        """Haar re-check near the tracked face. A detection whose expected pupils are far
        from the tracked ones means drift: re-initialise there. Several failed checks in a
        row while the eyes do not match mean the face is gone."""
        face = self._face
        assert face is not None
        width = axes.scale / 0.37
        centre = axes.point(0.0, 0.28)
        box = FaceBox(centre[0] - width / 2, centre[1] - width / 2, width, width)
        grey = cast(npt.NDArray[np.uint8], cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
        found = self._detector.faces_near(grey, box)
        if not found:
            face.verify_fail += 1
            if face.verify_fail >= 3 and face.unmatched > 0:
                self._lose()
                return False
            return True
        face.verify_fail = 0
        best = min(found, key=lambda b: float(np.hypot(*(b.centre - box.centre))))
        expected_right, expected_left = (
            best.point(*PUPIL_RIGHT_IN_BOX),
            best.point(*PUPIL_LEFT_IN_BOX),
        )
        drift = max(
            float(np.hypot(*(expected_right - face.pupil_right))),
            float(np.hypot(*(expected_left - face.pupil_left))),
        ) / max(axes.scale, 1.0)
        if drift > 0.6:
            saved = self._face
            self._face = None
            if not self._initialise(frame, [best]):
                self._face = saved
                return True
            return True
        return True
