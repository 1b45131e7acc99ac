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

Eyelids (``TrackerConfig.shut_lids``, issue 16): the measured lid gap of a shut eye often
stays near its open value, so a running calibration of each eye's open look
(``_track_lids.py``) decides when an eye is shut and then sets its lid gap near zero, so
the cartoon's eyes shut. Without a profile, brows and eyelids are made relative to the
user's rest, learnt online (``TrackerConfig.rest_relative``, ``profile.RestLearner``).

This file knows the state machine and the outputs; the parts live in
``sender/_track_*.py``.
"""

from __future__ import annotations

from collections import deque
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
    RecheckRegion,
    box_around,
    from_box,
    group_faces,
    recheck_image,
    split_windows,
    to_box,
)
from inkface.sender._track_eyes import (
    EyeModel,
    EyeResult,
    FaceMotion,
    adapt_model,
    learn_eye,
    looks_open,
    reacquire_eye,
    refine_model,
    track_eye,
)
from inkface.sender._track_lids import LidCalibration
from inkface.sender._track_mouth import (
    MouthModel,
    MouthResult,
    learn_mouth,
    learn_skin,
    skin_fraction,
    track_mouth,
)
from inkface.sender._track_util import FaceAxes, FloatArray, Image
from inkface.sender.profile import Profile, RestLearner

__all__ = ["FEATURE_COLUMNS", "Features", "FaceTracker", "Measurement", "TrackerConfig"]


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """Tracker settings, one field per tuning knob. Sizes are in units of the
    inter-pupil distance (IPD) unless a field says otherwise, so they hold for any face
    size; "fraction of ... ref" compares with what this eye or face looked like when open
    and tracked (adapted while tracking)."""

    # -- finding the face (Haar, then the iris detector) --------------------------------

    detect_width: int = 400
    """Frames are scaled to at most this many pixels (longer side) for the Haar face
    detector."""
    min_face: int = 48
    """Smallest face the detector looks for, source-frame pixels (a face this wide has an
    IPD of about 0.37 * min_face)."""
    detect_every: int = 1
    """While no face is tracked, run the detector on every n-th frame (at least 1)."""
    faces_tried: int = 3
    """Detected faces (best first) tried per search before the search counts as failed."""
    min_ipd_in_box: float = 0.25
    """Smallest IPD of a new face, as a fraction of its detected face box's width (for the
    Haar eyes and for the pupils found from them)."""
    max_ipd_in_box: float = 0.55
    """Largest IPD of a new face, fraction of the face box's width."""
    learn_search: float = 0.22
    """How far from where the detector puts a pupil the iris is searched for, IPD."""
    min_iris_contrast: float = 6.0
    """Smallest iris detector response (grey levels) for a new face's pupil to be taken."""
    min_skin_at_start: float = 0.3
    """Smallest fraction of skin-coloured pixels on the cheeks and nose of a new face."""
    min_profile_open: float = 0.05
    """Floor of the profile's open eyelid distance when it becomes an eye's reference,
    IPD."""
    learn_frames: int = 10
    """Tracked frames after (re)initialisation whose eye pictures are averaged into the
    templates."""

    # -- the eyes, every frame -----------------------------------------------------------

    eye_search: float = 0.3
    """How far from its previous place a pupil is searched, IPD."""
    closed_below: float = 0.55
    """Template correlation (-1..1) under which an eye counts as unmatched (closed, or
    lost) unless the iris detector finds it (``iris_fallback_*``); its pupil is kept
    from the previous frame."""
    iris_fallback_search: float = 0.18
    """How far from the prediction the iris detector looks for an unmatched eye, IPD."""
    iris_fallback_min: float = 0.6
    """Iris response an unmatched eye's fallback find needs, fraction of the eye's
    open-iris response."""
    closed_darkness: float = 0.55
    """An eye whose pupil is less dark below its lids than this fraction of the open
    eye's counts as closed (a lash line is not as dark as a pupil), and its pupil is kept
    from the previous frame too."""
    brow_search: float = 0.22
    """How far the brow is searched from the height above the pupil it was learnt at,
    IPD."""
    closed_openness: float = 0.82
    """An eye that looks less open than this fraction of its usual look (template match,
    iris response and lid distance against their recent medians) counts as closed in
    ``Measurement.eyes_closed``."""
    max_scale_step: float = 0.08
    """Largest change of the IPD from one frame to the next (fraction) for a pair of
    matched pupils; beyond it the eye that moved more is taken to have slipped and
    follows the other one instead."""
    max_roll_step: float = 0.12
    """Largest change of the roll from one frame to the next for a pair of matched pupils,
    radians (as ``max_scale_step``)."""
    pair_history: int = 8
    """A pair of matched pupils at the usual IPD (``max_scale_step``) whose roll is within
    ``max_roll_step`` of one of the last this many pairs both matched is no slip either,
    however far it is from last frame's: a pupil that slipped (onto a glasses rim) or was
    held while unseen left last frame's pair wrong, and its move back restores the
    earlier roll (0: only last frame's pair counts). The same rolls make a frame
    plausible (``max_roll_jump``)."""
    roll_min_score: float = 0.85
    """A pair of matched pupils at the usual IPD whose roll changed more than
    ``max_roll_step`` is still no slip when both match their eye's picture at least this
    well (fraction of the open eye's template match): a head shaken in a laugh rolls
    faster than a pupil slips."""
    reacquire_after: int = 5
    """Frames after which an unseen pupil is searched for again with the iris detector
    (not the template) around where it should be."""
    reacquire_search: float = 0.3
    """How far from where it should be an unseen pupil is searched for again, IPD."""
    reacquire_min_iris: float = 0.7
    """Iris response a pupil found again needs, fraction of the eye's open-iris response."""
    max_reacquire_scale_step: float = 0.15
    """Largest change of the IPD (fraction) that pupils found again may make; else the
    finds are dropped."""
    predict_motion: bool = True
    """Before the eyes are searched, last frame's pupils are moved as the upper face moved
    (``FaceMotion``: its picture matched within an IPD), so a fast head motion does not
    leave the pupil searches behind the eyes. False: searched where they were."""
    shut_lids: bool = True
    """Eyelids with the full range (issue 16): a running calibration of each eye's open
    look (template match, iris response, lid gap, texture across the eye: robust z-scores
    against their running medians; ``sender/_track_lids.py``, settings ``LidRule``) sets
    the lid gap near zero while the eye counts as shut, and keeps it at least half the
    usual gap while open. False: the lid gap as measured."""

    rest_relative: bool = True
    """Without a profile, the parameters are made relative to the user's rest brow height
    and eyelid opening, learnt online in the first tracked frames and whenever the face
    is still (``profile.RestLearner``), so a face at rest gives the neutral cartoon.
    False: without a profile the parameters are the raw ones."""

    # -- the eye models follow the open eye ----------------------------------------------

    eye_adapt_learning: float = 0.2
    """Per-frame rate at which an eye's open references follow it while learning."""
    eye_adapt: float = 0.02
    """Per-frame rate at which an eye's open references follow it after learning."""
    adapt_min_darkness: float = 0.75
    """An eye teaches its references only when its pupil is at least this dark, fraction
    of the open eye's darkness..."""
    adapt_min_opening: float = 0.5
    """... its lids at least this far apart, fraction of the open lid distance ..."""
    adapt_min_score: float = 0.9
    """... and its template match at least this good, fraction of the open eye's."""

    # -- is it still a face? -------------------------------------------------------------

    max_roll: float = 0.8
    """Largest head roll accepted, radians."""
    min_scale_ratio: float = 0.75
    """Smallest IPD of a frame's pupils (after slips are corrected), fraction of the
    smoothed IPD, for the frame to be plausible."""
    max_scale_ratio: float = 1.33
    """Largest IPD of a frame's pupils, fraction of the smoothed IPD."""
    max_roll_jump: float = 0.3
    """Largest change of roll from the last frame for a frame to be plausible, radians."""
    scale_smoothing: float = 0.1
    """Per-frame rate at which the smoothed IPD follows the measured one."""
    min_skin: float = 0.4
    """Smallest fraction of skin-coloured pixels on the cheeks and nose, relative to the
    fraction at initialisation, for the face to count as present."""
    skin_sigma: float = 3.0
    """A pixel is skin-coloured within this many standard deviations of the learnt skin
    chroma."""
    lost_after: int = 4
    """Consecutive implausible frames after which the face counts as lost."""
    max_unmatched: int = 60
    """Consecutive frames with both eyes unmatched after which the tracker re-initialises
    (a template learnt from a bad frame heals itself this way)."""

    # -- the mouth -----------------------------------------------------------------------

    min_mouth_drop: float = 0.6
    """Highest a mouth's centre may sit, IPD below the pupils' midpoint."""
    max_mouth_drop: float = 1.9
    """Lowest a mouth's centre may sit, IPD below the pupils' midpoint."""
    min_mouth_width: float = 0.3
    """Narrowest mouth (corner to corner), IPD."""
    max_mouth_width: float = 1.8
    """Widest mouth (corner to corner), IPD."""
    min_lip_drop: float = 0.5
    """Highest the upper lip and the mouth corners may sit, IPD below the pupils' midpoint
    (the nostrils are about 0.6 below): a mouth above it is no mouth."""
    max_mouth_side: float = 1.0
    """Farthest a mouth corner may sit from the face's vertical through the pupils'
    midpoint, IPD (outside the lower face)."""
    mouth_max_jump: float = 0.5
    """A mouth point (corner or lip mid point) that moves farther than this from the last
    good mouth, IPD in the face's frame, rejects the frame's mouth: the last good one is
    held (``mouth_hold`` frames), then the new place is taken (re-acquired). (0.3 cost
    liveportrait_d12 4 % of its tracked frames in big laughs; 0.5 keeps them: 0.962.)"""
    mouth_hold: int = 5
    """Frames for which a lost mouth is held where it last was on the face (while the
    lips are searched for again) before frames count as untracked."""
    colour_adapt: float = 0.005
    """Per-frame rate at which the lip and skin models follow the current frame."""
    colour_every: int = 4
    """The colour models are fitted on every n-th tracked frame (at least 1), at
    ``colour_every * colour_adapt`` (fitting is the costliest step of a frame)."""
    colour_from: int = 2
    """Tracked frames after (re)initialisation before the colour models start to follow."""
    colour_max_area: float = 1.5
    """The colour models follow only a mouth whose blob area is at most this fraction of
    its recent median (a blob grown onto the chin must not teach that chin is lip)."""

    # -- the Haar re-check ---------------------------------------------------------------

    verify_every: int = 30
    """While tracking, re-check the face with the detector near its current place every
    n frames (0: never)."""
    max_drift: float = 0.6
    """A re-check detection whose expected pupils are farther than this from the tracked
    ones (IPD) re-initialises there."""
    verify_failures: int = 3
    """Re-checks in a row that find no face, while an eye is unmatched, after which the
    face counts as lost."""
    verify_parts: int = 5
    """A re-check is spread over this many tracked frames (each scans its share of the
    detector's window sizes, smallest first, in the picture of its first frame; usually
    5 sizes), so that no frame stalls; the detections, moved with the face, are grouped
    and judged on the last (at least 1)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, int | float) and value < 0:
                raise ValueError(f"TrackerConfig.{f.name} must not be negative, got {value}")
        for name in ("detect_every", "colour_every", "verify_parts"):
            if getattr(self, name) < 1:
                raise ValueError(f"TrackerConfig.{name} must be at least 1")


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
class _Recheck:
    """A Haar re-check spread over frames: the picture it scans (its first frame's
    region), the window size ranges still to scan, and the raw detections so far,
    relative to that region's face box (the face moves on meanwhile)."""

    region: RecheckRegion
    image: Image
    windows: list[tuple[int, int]]
    found: list[tuple[float, float, float, float]] = field(default_factory=list)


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
    recheck: _Recheck | None = None  # a re-check under way (``verify_parts``)
    lids: LidCalibration = field(default_factory=LidCalibration)
    motion: FaceMotion = field(default_factory=FaceMotion)
    # the roll of the last frames whose pupils were both matched (``pair_history``)
    rolls: deque[float] = field(default_factory=deque)  # maxlen: ``pair_history``
    both_matched: bool = False  # this frame's pupils both matched, neither slipped


class FaceTracker:
    """The tracker. ``update(frame)`` once per frame, in order; see the module docstring."""

    def __init__(self, config: TrackerConfig | None = None, profile: Profile | None = None) -> None:
        self.config = config or TrackerConfig()
        self.profile = profile
        cfg = self.config
        self._detector = Detector(
            cfg.detect_width, cfg.min_face, (cfg.min_ipd_in_box, cfg.max_ipd_in_box)
        )
        self._face: _Face | None = None
        self._since_detect = 0
        self._last_centre: FloatArray | None = None
        self._rest = RestLearner()

    @property
    def state(self) -> str:
        if self._face is None:
            return _SEARCHING
        return _LEARNING if self._face.learnt < self.config.learn_frames else _TRACKING

    # -- the frame loop --------------------------------------------------------------

    def update(self, frame: npt.NDArray[np.uint8]) -> Measurement:
        """Track one BGR uint8 frame (H, W, 3); grey (H, W) frames are accepted too."""
        image = np.asarray(frame)
        if image.ndim == 2:
            image = cast(Image, cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"frame must be BGR uint8 (H, W, 3), got {image.dtype} {image.shape}")
        if self._face is None:
            due = self._since_detect % self.config.detect_every == 0
            self._since_detect += 1
            if not due or not self._initialise(image):
                return self._untracked()
        return self._track(image)

    def _untracked(self) -> Measurement:
        if self._face is not None:  # a frame the lid calibration does not see
            self._face.lids.frame_lost()
        return Measurement(False, _NAN10, _NAN10, None, (False, False), self.state)

    # -- initialisation --------------------------------------------------------------

    def _initialise(self, frame: Image, boxes: list[FaceBox] | None = None) -> bool:
        grey = cast(Image, cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
        if boxes is None:
            boxes = self._detector.faces(grey, near=self._last_centre)
        for box in boxes[: self.config.faces_tried]:
            face = self._learn(frame, grey, box)
            if face is not None:
                self._face = face
                self._since_detect = 0
                return True
        return False

    def _ipd_fits(self, axes: FaceAxes, box: FaceBox) -> bool:
        cfg = self.config
        return cfg.min_ipd_in_box * box.w <= axes.scale <= cfg.max_ipd_in_box * box.w

    def _learn(self, frame: Image, grey: Image, box: FaceBox) -> _Face | None:
        """Learn a face in a detected box: the Haar eyes (else the box's usual pupil
        places) give the iris detector where to look."""
        priors = self._detector.eyes(grey, box)
        candidates = [priors] if priors is not None else []
        candidates.append((box.point(*PUPIL_RIGHT_IN_BOX), box.point(*PUPIL_LEFT_IN_BOX)))
        for right0, left0 in candidates:
            axes0 = FaceAxes.from_pupils(right0, left0)
            if self._ipd_fits(axes0, box):
                face = self._learn_at(frame, box, axes0, right0, left0)
                if face is not None:
                    return face
        return None

    def _learn_at(
        self, frame: Image, box: FaceBox, axes0: FaceAxes, right0: FloatArray, left0: FloatArray
    ) -> _Face | None:
        """Learn both eyes, the skin and the lips of a face whose pupils are about at
        ``right0`` and ``left0`` (``axes0``); None unless all of it fits a face in
        ``box``."""
        cfg = self.config
        learnt_right = learn_eye(
            frame, right0, axes0, search=cfg.learn_search, min_contrast=cfg.min_iris_contrast
        )
        learnt_left = learn_eye(
            frame, left0, axes0, search=cfg.learn_search, min_contrast=cfg.min_iris_contrast
        )
        if learnt_right is None or learnt_left is None:
            return None
        (model_right, pupil_right), (model_left, pupil_left) = learnt_right, learnt_left
        axes = FaceAxes.from_pupils(pupil_right, pupil_left)
        if not self._ipd_fits(axes, box) or abs(axes.angle) > cfg.max_roll:
            return None
        skin = learn_skin(frame, axes)
        if skin is None:
            return None
        mouth = learn_mouth(frame, axes)
        if mouth is None:
            return None
        skin_ref = skin_fraction(frame, axes, skin, cfg.skin_sigma)
        if skin_ref < cfg.min_skin_at_start:
            return None
        if self.profile is not None:
            model_left.open_ref = max(self.profile.eye_open[0], cfg.min_profile_open)
            model_right.open_ref = max(self.profile.eye_open[1], cfg.min_profile_open)
        return _Face(
            model_left,
            model_right,
            mouth,
            skin,
            skin_ref,
            pupil_left,
            pupil_right,
            axes.scale,
            rolls=deque(maxlen=cfg.pair_history),
        )

    # -- tracking: one frame, step by step -----------------------------------------------

    def _track(self, frame: Image) -> Measurement:
        """Track the face: find the eyes, place the pupils, check the geometry, find the
        mouth, check the face is still there; then keep the frame, re-check it now and
        then with the detector, and measure it."""
        face = self._face
        assert face is not None
        predicted = FaceAxes.from_pupils(face.pupil_right, face.pupil_left)
        # last frame's pupils, the smoothed size
        search_axes = FaceAxes(predicted.origin, predicted.across, predicted.down, face.scale)
        left, right, pupil_left, pupil_right = self._locate_eyes(
            frame, face, predicted, search_axes
        )
        axes = FaceAxes.from_pupils(pupil_right, pupil_left)
        mouth = (
            self._find_mouth(frame, face, axes) if self._plausible(face, axes, predicted) else None
        )
        skin_axes = axes if mouth is not None else search_axes
        if not self._still_there(frame, face, skin_axes, left, right, mouth is not None):
            self._lose()
            return self._untracked()
        if mouth is None:
            return self._untracked()
        self._commit(frame, face, axes, left, right, pupil_left, pupil_right)
        if not self._recheck(frame, face, axes):
            return self._untracked()
        return self._measurement(frame, axes, left, right, pupil_left, pupil_right, mouth)

    def _track_eye(
        self, frame: Image, predicted: FloatArray, axes: FaceAxes, model: EyeModel
    ) -> EyeResult:
        cfg = self.config
        return track_eye(
            frame,
            predicted,
            axes,
            model,
            closed_below=cfg.closed_below,
            search=cfg.eye_search,
            closed_darkness=cfg.closed_darkness,
            fallback_search=cfg.iris_fallback_search,
            fallback_min_iris=cfg.iris_fallback_min,
            brow_search=cfg.brow_search,
        )

    def _locate_eyes(
        self, frame: Image, face: _Face, predicted: FaceAxes, search_axes: FaceAxes
    ) -> tuple[EyeResult, EyeResult, FloatArray, FloatArray]:
        """Both eyes near last frame's pupils, and this frame's pupils: (left, right,
        pupil_left, pupil_right). A slipped eye counts as not found; pupils unseen for
        ``reacquire_after`` frames are searched for again (``_place_pupils``). Last frame's
        pupils are first moved with the face (``FaceMotion``, ``predict_motion``)."""
        if self.config.predict_motion:
            shift = face.motion.follow(frame, face.pupil_right, face.pupil_left, search_axes)
            face.pupil_left, face.pupil_right = face.pupil_left + shift, face.pupil_right + shift
        right = self._track_eye(frame, face.pupil_right, search_axes, face.eye_right)
        left = self._track_eye(frame, face.pupil_left, search_axes, face.eye_left)
        tracked_left, tracked_right = left.pupil, right.pupil
        left, right = self._drop_slipped(face, predicted, left, right)
        face.both_matched = left.found and right.found  # before any find by ``_reacquire``
        face.lost_left = 0 if left.found else face.lost_left + 1
        face.lost_right = 0 if right.found else face.lost_right + 1
        if max(face.lost_left, face.lost_right) >= self.config.reacquire_after:
            left, right = self._reacquire(frame, face, search_axes, left, right)
        return left, right, *_place_pupils(face, left, right, tracked_left, tracked_right)

    def _drop_slipped(
        self, face: _Face, predicted: FaceAxes, left: EyeResult, right: EyeResult
    ) -> tuple[EyeResult, EyeResult]:
        """Both matched, but the pair must still look like the same face: the inter-pupil
        distance changes slowly and the head does not roll 10 degrees in a frame (from
        last frame's pair, or from one of the recent pairs both seen: ``pair_history``).
        If not, the eye that moved more is the one that slipped (onto a lash line, an
        eyebrow, a glasses rim): it counts as not found."""
        if not (left.found and right.found):
            return left, right
        cfg = self.config
        pair = FaceAxes.from_pupils(right.pupil, left.pupil)
        rolls = [predicted.angle, *face.rolls]
        if abs(pair.scale / face.scale - 1.0) <= cfg.max_scale_step and (
            any(abs(pair.angle - angle) <= cfg.max_roll_step for angle in rolls)
            or self._rolled_fast(face, pair, left, right)
        ):
            return left, right
        if np.hypot(*(left.pupil - face.pupil_left)) > np.hypot(*(right.pupil - face.pupil_right)):
            return replace(left, found=False), right
        return left, replace(right, found=False)

    def _rolled_fast(self, face: _Face, pair: FaceAxes, left: EyeResult, right: EyeResult) -> bool:
        """The head rolled faster than ``max_roll_step`` (shaken in a laugh): both pupils
        match their eye's picture about as well as the open eye does (a pupil that
        slipped onto a rim, a brow or a lash line does not), and the roll is within
        ``max_roll_jump`` of the last pair both seen."""
        cfg = self.config
        least = cfg.roll_min_score
        return (
            bool(face.rolls)
            and abs(pair.angle - face.rolls[-1]) <= cfg.max_roll_jump
            and left.score >= least * face.eye_left.score_ref
            and right.score >= least * face.eye_right.score_ref
        )

    def _reacquire(
        self, frame: Image, face: _Face, axes: FaceAxes, left: EyeResult, right: EyeResult
    ) -> tuple[EyeResult, EyeResult]:
        """Search again, with the iris detector, for pupils unseen for a while (a long
        blink, a glance far off): where the other (seen) pupil says they should be, else
        where they were. A find must keep the inter-pupil distance; a find counts as
        seen (and resets the eye's count of unseen frames)."""
        cfg = self.config
        offset = face.pupil_left - face.pupil_right
        found_left = found_right = None
        if face.lost_left >= cfg.reacquire_after:
            expected = right.pupil + offset if right.found else face.pupil_left
            found_left = self._reacquire_eye(frame, expected, axes, face.eye_left)
        if face.lost_right >= cfg.reacquire_after:
            expected = left.pupil - offset if left.found else face.pupil_right
            found_right = self._reacquire_eye(frame, expected, axes, face.eye_right)
        if found_left is None and found_right is None:
            return left, right
        new_left = found_left if found_left is not None else left.pupil
        new_right = found_right if found_right is not None else right.pupil
        scale = float(np.hypot(*(new_left - new_right)))
        if abs(scale / face.scale - 1.0) > cfg.max_reacquire_scale_step:
            return left, right
        if found_left is not None:
            left = replace(left, pupil=found_left, found=True)
            face.lost_left = 0
        if found_right is not None:
            right = replace(right, pupil=found_right, found=True)
            face.lost_right = 0
        return left, right

    def _reacquire_eye(
        self, frame: Image, expected: FloatArray, axes: FaceAxes, model: EyeModel
    ) -> FloatArray | None:
        cfg = self.config
        return reacquire_eye(
            frame,
            expected,
            axes,
            model,
            search=cfg.reacquire_search,
            min_iris=cfg.reacquire_min_iris,
        )

    def _plausible(self, face: _Face, axes: FaceAxes, predicted: FaceAxes) -> bool:
        """The pupils still make a face: about last frame's size, about the roll of last
        frame or of a recent pair both seen (``pair_history``), and not rolled too far."""
        cfg = self.config
        angles = [predicted.angle, *face.rolls]
        return (
            cfg.min_scale_ratio * face.scale <= axes.scale <= cfg.max_scale_ratio * face.scale
            and abs(axes.angle) <= cfg.max_roll
            and min(abs(axes.angle - angle) for angle in angles) <= cfg.max_roll_jump
        )

    def _find_mouth(self, frame: Image, face: _Face, axes: FaceAxes) -> MouthResult | None:
        """The mouth below these pupils; a mouth lost for a moment (a hand, motion blur)
        is held where it was on the face for up to ``mouth_hold`` frames."""
        cfg = self.config
        mouth = track_mouth(
            frame,
            axes,
            face.mouth,
            self._colour_rate(face),
            max_adapt_area=cfg.colour_max_area,
        )
        local = _to_local(mouth, axes) if mouth is not None else None
        if local is not None and not (
            cfg.min_mouth_drop <= local.centre[1] <= cfg.max_mouth_drop
            and cfg.min_mouth_width <= local.width <= cfg.max_mouth_width
            and self._on_lower_face(local)
        ):
            mouth = local = None
        if (
            local is not None
            and face.mouth_missing < cfg.mouth_hold
            and self._mouth_jumped(face, local)
        ):
            # a jump: hold the last good mouth; held long enough, the new place is
            # taken (the mouth really is there now: re-acquired)
            face.mouth_missing += 1
            assert face.mouth_local is not None
            return _from_local(face.mouth_local, axes)
        if local is not None:
            face.mouth_missing = 0
            face.mouth_local = local
        elif face.mouth_local is not None and face.mouth_missing < cfg.mouth_hold:
            face.mouth_missing += 1
            mouth = _from_local(face.mouth_local, axes)
        return mouth

    def _on_lower_face(self, local: MouthResult) -> bool:
        """The mouth's points lie below the nostrils and inside the lower face."""
        cfg = self.config
        points = np.array([local.corner_left, local.corner_right, local.lip_upper])
        return bool(
            (points[:, 1] >= cfg.min_lip_drop).all()
            and (np.abs(points[:2, 0]) <= cfg.max_mouth_side).all()
        )

    def _mouth_jumped(self, face: _Face, local: MouthResult) -> bool:
        """A mouth point moved more than ``mouth_max_jump`` from the last good mouth."""
        last = face.mouth_local
        if last is None:
            return False
        pairs = (
            (local.corner_left, last.corner_left),
            (local.corner_right, last.corner_right),
            (local.lip_upper, last.lip_upper),
            (local.lip_lower, last.lip_lower),
        )
        moved = max(float(np.hypot(*(a - b))) for a, b in pairs)
        return moved > self.config.mouth_max_jump

    def _colour_rate(self, face: _Face) -> float:
        """How far the colour models follow this frame: ``colour_every`` frames' worth on
        every ``colour_every``-th frame (they change slowly; fitting them is the costliest
        step of a frame), nothing on the others."""
        cfg = self.config
        due = face.learnt >= cfg.colour_from and face.learnt % cfg.colour_every == 0
        return cfg.colour_every * cfg.colour_adapt if due else 0.0

    def _still_there(
        self,
        frame: Image,
        face: _Face,
        skin_axes: FaceAxes,
        left: EyeResult,
        right: EyeResult,
        plausible: bool,
    ) -> bool:
        """Count this frame into the face's lost counters: False once the face counts as
        lost (no skin where it should be, ``lost_after`` implausible frames in a row, or
        both eyes unmatched for more than ``max_unmatched`` frames)."""
        cfg = self.config
        present = (
            skin_fraction(frame, skin_axes, face.skin, cfg.skin_sigma)
            >= cfg.min_skin * face.skin_ref
        )
        face.unmatched = 0 if (left.found or right.found) else face.unmatched + 1
        if not present:
            face.bad = cfg.lost_after
        elif not plausible:
            face.bad += 1
        else:
            face.bad = 0
        return not (face.bad >= cfg.lost_after or face.unmatched > cfg.max_unmatched)

    def _commit(
        self,
        frame: Image,
        face: _Face,
        axes: FaceAxes,
        left: EyeResult,
        right: EyeResult,
        pupil_left: FloatArray,
        pupil_right: FloatArray,
    ) -> None:
        """Keep a tracked frame: the pupils, the smoothed size, and what the eye models
        learn from it."""
        cfg = self.config
        face.pupil_right, face.pupil_left = pupil_right, pupil_left
        if face.both_matched:
            face.rolls.append(axes.angle)  # the last ``pair_history`` kept (its maxlen)
        rate = cfg.scale_smoothing
        face.scale = (1.0 - rate) * face.scale + rate * axes.scale
        self._last_centre = axes.origin
        learning = face.learnt < cfg.learn_frames
        for model, result in ((face.eye_left, left), (face.eye_right, right)):
            if learning:
                refine_model(model, frame, result, axes)
            adapt_model(
                model,
                result,
                cfg.eye_adapt_learning if learning else cfg.eye_adapt,
                min_darkness=cfg.adapt_min_darkness,
                min_opening=cfg.adapt_min_opening,
                min_score=cfg.adapt_min_score,
            )
        face.learnt += 1

    def _verify_due(self, face: _Face) -> bool:
        every = self.config.verify_every
        return bool(every) and face.learnt % every == 0

    def _recheck(self, frame: Image, face: _Face, axes: FaceAxes) -> bool:
        """This frame's part of the Haar re-check near the face: started every
        ``verify_every`` frames on that frame's picture of the face, whose window sizes
        are scanned a piece a frame over ``verify_parts`` tracked frames
        (``split_windows``); on the last piece, judge what all found, moved with the
        face (``_verify``). False when that loses the face."""
        if face.recheck is None:
            if not self._verify_due(face):
                return True
            height, width = frame.shape[:2]
            region = RecheckRegion.around(box_around(axes), width, height)
            if not region.usable:
                return self._verify(frame, axes, [])
            windows = split_windows(region, self.config.verify_parts)
            face.recheck = _Recheck(region, recheck_image(frame, region), windows)
        pending = face.recheck
        if pending.windows:
            found = self._detector.scan(pending.image, pending.region, pending.windows.pop(0))
            pending.found += [to_box(pending.region.box, b) for b in found]
        if pending.windows:
            return True
        face.recheck = None
        box = box_around(axes)
        return self._verify(frame, axes, group_faces([from_box(box, b) for b in pending.found]))

    def _measurement(
        self,
        frame: Image,
        axes: FaceAxes,
        left: EyeResult,
        right: EyeResult,
        pupil_left: FloatArray,
        pupil_right: FloatArray,
        mouth: MouthResult,
    ) -> Measurement:
        """The frame's Measurement: feature points, parameters, blinks (``axes``: those of
        the pupils). The eye models are the current face's (a re-check may just have
        re-initialised it)."""
        face = self._face
        assert face is not None
        if self.config.shut_lids:
            looking_open = (looks_open(face.eye_left, left), looks_open(face.eye_right, right))
            left, right = _calibrated_lids(left, right, face.lids, axes, looking_open)
        features = _features(left, right, pupil_left, pupil_right, mouth)
        height, width = frame.shape[:2]
        raw = parameters_from_geometry(features.geometry(), (width, height))
        raw.setflags(write=False)
        if self.profile is not None:
            params = self.profile.normalise(raw)
        elif self.config.rest_relative:
            self._rest.add(raw)
            params = self._rest.relative(raw)
        else:
            params = raw
        if params is not raw:
            params.setflags(write=False)
        # how open each eye looks (one median of its history each: the costly part)
        openness = (face.eye_left.openness(left), face.eye_right.openness(right))
        closed = (self._closed(left, openness[0]), self._closed(right, openness[1]))
        return Measurement(
            True,
            params,
            raw,
            features,
            closed,
            self.state,
            mouth.polygon,
            (left.score, right.score, mouth.area),
            _diagnostics(face, left, right, openness),
        )

    def _closed(self, result: EyeResult, openness: float) -> bool:
        """Blink: no pupil seen, or the eye looks much less open than it usually does
        (``openness``: ``EyeModel.openness`` of ``result``: template match, iris, lid
        distance)."""
        return not result.found or openness < self.config.closed_openness

    def _lose(self) -> None:
        if self._face is not None:
            self._last_centre = (self._face.pupil_left + self._face.pupil_right) / 2
        self._face = None
        self._since_detect = 0

    def _verify(self, frame: Image, axes: FaceAxes, found: list[FaceBox]) -> bool:
        """Judge a Haar re-check near the tracked face (``found``: the faces it
        detected); False when it loses the face. A detection
        whose expected pupils are far from the tracked ones means drift: re-initialise
        there (keeping the old face if that fails). ``verify_failures`` failed checks in
        a row while an eye does not match mean the face is gone."""
        face = self._face
        assert face is not None
        cfg = self.config
        box = box_around(axes)
        if not found:
            face.verify_fail += 1
            if face.verify_fail >= cfg.verify_failures and face.unmatched > 0:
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
        if drift > cfg.max_drift:
            self._face = None
            if not self._initialise(frame, [best]):
                self._face = face
        return True


def _place_pupils(
    face: _Face,
    left: EyeResult,
    right: EyeResult,
    tracked_left: FloatArray,
    tracked_right: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """This frame's (left, right) pupils: a seen eye's pupil where it was tracked to, an
    unseen (closed, slipped) eye's moved with the seen one, both kept when neither is
    seen. Note: a pupil found again by ``_reacquire`` counts as seen, but its own place
    stays where ``track_eye`` put it; only the other eye follows the find."""
    if right.found and not left.found:
        return face.pupil_left + (right.pupil - face.pupil_right), tracked_right
    if left.found and not right.found:
        return tracked_left, face.pupil_right + (left.pupil - face.pupil_left)
    if not left.found and not right.found:
        return face.pupil_left, face.pupil_right
    return tracked_left, tracked_right


def _calibrated_lids(
    left: EyeResult,
    right: EyeResult,
    lids: LidCalibration,
    axes: FaceAxes,
    looks_open: tuple[bool, bool] = (True, True),
) -> tuple[EyeResult, EyeResult]:
    """Both eyes with their lid gaps from the running calibration (``LidCalibration``):
    each eye's lids moved symmetrically about their midpoint along the face's vertical."""
    gap_left, gap_right = lids.update(_lid_cues(left), _lid_cues(right), looks_open)
    return _with_gap(left, gap_left, axes), _with_gap(right, gap_right, axes)


def _lid_cues(result: EyeResult) -> tuple[float, float, float, float]:
    return (result.score, result.iris, result.opening, result.texture)


def _with_gap(result: EyeResult, opening: float, axes: FaceAxes) -> EyeResult:
    middle = (result.lid_top + result.lid_bottom) / 2.0
    half = 0.5 * opening * axes.scale * axes.down
    return replace(result, lid_top=middle - half, lid_bottom=middle + half, opening=opening)


def _features(
    left: EyeResult,
    right: EyeResult,
    pupil_left: FloatArray,
    pupil_right: FloatArray,
    mouth: MouthResult,
) -> Features:
    """The feature points: lids and brows move with their pupil's placed position."""
    shift_left, shift_right = pupil_left - left.pupil, pupil_right - right.pupil
    return Features(
        pupil_left=pupil_left,
        pupil_right=pupil_right,
        eyelid_left_top=left.lid_top + shift_left,
        eyelid_left_bottom=left.lid_bottom + shift_left,
        eyelid_right_top=right.lid_top + shift_right,
        eyelid_right_bottom=right.lid_bottom + shift_right,
        brow_left=left.brow + shift_left,
        brow_right=right.brow + shift_right,
        mouth_left=mouth.corner_left,
        mouth_right=mouth.corner_right,
        lip_upper=mouth.lip_upper,
        lip_lower=mouth.lip_lower,
    )


def _diagnostics(
    face: _Face, left: EyeResult, right: EyeResult, openness: tuple[float, float]
) -> dict[str, float]:
    return {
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
        # relative to the open iris (at least 1 grey level, no division by zero)
        "iris_left": left.iris / max(face.eye_left.iris_ref, 1.0),
        "iris_right": right.iris / max(face.eye_right.iris_ref, 1.0),
        "openness_left": openness[0],
        "openness_right": openness[1],
    }
