"""The minimum-delay moving-object detector (after Lao & Sundaramoorthi, CVPR 2017;
REFERENCE.md sec. 5).

Per frame: dense flow; the background homography; the residual of the background-only model
(the flow that the camera's motion does not explain, robustly normalised by its own spread);
per-pixel evidence accumulated CUSUM-style along the composed background warps, so that each
scene point keeps its own evidence and the run's start estimates its change time; candidate
regions as connected components of positive evidence; a region's log-likelihood ratio is the
sum of its pixels' evidence; an object is declared when it reaches the threshold b and its own
motion explains the frame's brightness better than the background does. Declared objects are
followed (their masks carried by the flow, kept a while when no residual marks them) so they
are declared once, and a region that moves with a followed object next to it is its part.

The steps live in rooms of their own: ``_evidence`` (per-pixel log-likelihood ratios),
``_regions`` (candidate regions and followed objects, shared with the baselines), ``_refine``
(colour) and ``_background`` (the camera's motion).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import cv2
import numpy as np

from kinetrack.detection._background import (
    GRID_STEP,
    BackgroundResult,
    FocusOfExpansion,
    background_field,
    estimate_background,
    fit_epipole,
    focus_of_expansion,
    parallax_field,
)
from kinetrack.detection._evidence import (
    PreChangeStatistics,
    brightness_difference,
    local_scale,
    motion_support,
    normal_motion,
    photometric_residual,
    select_quantiles,
    warp_variance_scale,
)
from kinetrack.detection._refine import refine_window_with_brightness, refine_with_brightness, refine_with_colour
from kinetrack.detection._regions import (
    BORDER_MARGIN_PX,
    MERGE_OVERLAP,
    FollowedObject,
    candidate_regions,
    extend_to_border,
    follow_objects,
    group_parts,
    inside_objects,
    leaving_view,
    mostly_within,
    part_zone,
    reported_boxes,
    same_motion,
    segment_by_motion,
    shifted,
    split_movers,
    union,
)
from kinetrack.flow import dense
from kinetrack.image import as_uint8, check_image, to_gray

__all__ = ["Declaration", "DetectorConfig", "DetectorState", "MinimumDelayDetector"]

NOISE_HISTORY = 10  # frames of the brightness noise scale that a scene change is measured against
SETTLE_FRAMES = 3  # after a scene change, frames whose evidence is not kept (the change may still be under way)
PARALLAX_CELLS = 8  # cells of the parallax field along the longer side when background_cells is 0
LOCAL_CELLS = 8  # cells along the longer side in which each place's brightness noise is learned (DetectorConfig.local_cells)
APERTURE_COHERENCE = 0.6  # a region this one-dimensional (structure tensor's coherence, :func:`normal_motion`) ...
APERTURE_ALIGNMENT = 0.7  # ... whose motion is this much along its gradient is a misplaced edge (DetectorConfig.aperture_check)
REFUSED_FRAMES = 5  # frames a refused edge is followed unannounced (its evidence spent), then forgotten
PARALLAX_ACROSS = 0.2  # a region's residual within this fraction of its length of the line to the focus of expansion is along it ...
PARALLAX_ACROSS_SPREADS = 2.5  # ... or within this many times the static scene's spread across those lines (FocusOfExpansion.across)
FOCUS_MEMORY = 10  # frames a focus of expansion found stands in for one a frame does not show
FLOW_GRID_MIN_PX = 160  # the "fast" flow's finest level is at least this wide (:func:`flow_options`)
PARALLAX_RING_RATIO = 8.0  # ... a static point's parallax when at most this many times the parallax of the background around it (DetectorConfig.parallax_check)
SPLIT_JOIN_FRACTION = 0.2  # ... apart only where the gap between them is clearly the background's: 80 % of its pixels that tell (DAVIS: 0.4-0.6 inside one deforming object)
SPLIT_MIN_SHARE = 0.25  # ... and each at least this share of the largest (smaller: fragments the cut broke off one object)
SPLIT_NECK_PX = 2  # movers side by side whose brightness-cut masks touch through a neck narrower than twice this are split apart (DetectorConfig.split_by_brightness)


@dataclass(frozen=True, kw_only=True)
class DetectorConfig:
    """Settings of :class:`MinimumDelayDetector`.

    Parameters
    ----------
    threshold : float
        b: a region is declared when the sum of its pixels' log-likelihood ratios reaches it.
        Larger: fewer false alarms, longer delay.
    drift : float
        kappa, subtracted from each pixel's normalised squared residual every frame; the
        residual of a background pixel (chi-square with 2 degrees of freedom, mean 2) must fall
        below it on average for its evidence to stay near 0.
    saturation : float
        beta, the largest normalised squared residual a pixel contributes per frame (rho(y) =
        min(y^2, beta), robust to flow outliers).
    min_area : int
        Regions smaller than this (px) are not candidates.
    flow_method : str
        Method of :func:`kinetrack.flow.dense`. "fast" is estimated down to a pyramid level
        chosen from the working width (:func:`flow_options`): a quarter of the resolution from
        640 px up, finer below, so that the flow resolves as much of the view at every size
        (CDnet highway, 320x240, at half its resolution, 2026-12-25: precision 0.92 -> 0.96,
        objects recalled 17/49 -> 20/49; a still, shaking 160x120 scene with nothing moving,
        whose largest candidate log Lambda reached 16 000, three times the threshold, at a
        quarter, leaves no candidate at the full resolution).
    working_width : int or None
        Work (flow, residuals, evidence, regions) on frames resized to this width, the aspect
        kept, when they are wider; declarations, masks, boxes and the background's homography
        are reported at the full resolution. None: the full resolution. The default, the DAVIS
        dev set's width, keeps it (854 px wide), vtest.avi (768) and the synthetic suite (640)
        at their own resolution; 1280x720 and 1920x1080 video runs at 854x480. ``threshold``
        and ``min_area`` keep their meaning in full-resolution pixels (a region's log Lambda is
        its working pixels' sum times the area each stands for); ``min_sigma`` is in working
        pixels (the flow's accuracy there).
    min_sigma : float
        Floor of the residual's noise scale, px at the working resolution: dense flow is not
        more accurate than this, so smaller residuals are noise however still the frame is.
    accumulate : bool
        Carry the evidence over frames (the method). False gives the single-frame residual
        thresholding baseline with the same residual, regions and threshold.
    photometric : bool
        Add the brightness residual of the background-only warp to the flow residual (the
        method's data term; :func:`photometric_residual`).
    photometric_drift : float
        Subtracted from each pixel's normalised brightness residual (chi-square with 1 degree of
        freedom, mean 1, for a background pixel) every frame.
    min_intensity_sigma : float
        Floor of the brightness noise scale (intensities in [0, 1]).
    aperture_check : bool
        Do not declare a region whose image is one-dimensional (a pole, a fence, a painted
        line: the coherence of its structure tensor at least APERTURE_COHERENCE) and whose motion
        against the background is along its gradient (APERTURE_ALIGNMENT of it, :func:`normal_motion`):
        by the aperture problem that is all that a static edge misplaced by the background's
        homography (depth parallax, a second plane) shows, and all that a mover of that shape
        could show. A mover blurred by its own motion has its edges along that motion, and is
        declared. Only where the camera moves (the background's median motion above
        ``min_sigma``): a still camera misplaces no edge.
    parallax_check : bool
        Do not declare a region whose motion is a static point's parallax under a camera moving
        forwards or backwards (a car's, a walker's): where the homography's residuals show a
        focus of expansion in the view (:func:`focus_of_expansion`), a region whose residual
        runs along the line from the focus (within PARALLAX_ACROSS of its length, or
        PARALLAX_ACROSS_SPREADS times the static scene's spread across those lines), with the
        sign of the parallax of the background around it and no more than PARALLAX_RING_RATIO
        times it (its neighbours, within a quarter of its size: a static point's depth is near
        theirs, a mover's motion is its own). A mover that crosses the lines from the focus is declared; one moving along them
        as fast as the scene's parallax there cannot be told from it in two frames.
    min_motion_support : float
        A region that reaches the threshold is declared only if its own motion (the median flow
        of its pixels) explains the brightness better than the background warp does, by this
        much per pixel (normalised squared residuals, :func:`motion_support`). ``-inf``: no
        check.
    scene_change_ratio : float
        A frame is a scene change (a cut, a flash, the return from a fade to black, something
        covering the lens), not a moving object, when the brightness noise scale σ_n of the
        background warp's residual (measured in the flattest quarter of the pixels, where no
        motion shows) exceeds this many times its median over the last NOISE_HISTORY frames: the
        evidence, the followed objects and their run starts are reset, and
        :attr:`DetectorState.scene_change` says so.
    scene_change_fraction : float
        Also a scene change when the background model fails to explain (per-pixel log-likelihood
        ratio above 0) more than this fraction of the view.
    brightness_refinement : bool
        Cut a declared object's mask down to the pixels that its own motion explains better than
        the background's warp by brightness (:func:`refine_with_brightness`): dense flow blurs
        an object's motion into a halo two to three times its width.
    follow_by_brightness : bool
        Also cut each followed object's mask, every frame, to the pixels its own warp explains
        by brightness, so that its trail does not drag its motion towards the background's
        (:meth:`MinimumDelayDetector._sharpen_followed`), and its box stays on the object
        instead of spreading over its halo and the ground around it.
    follow_by_match : bool
        Move each followed object by its own motion into the frame (the median flow of its
        pixels then), confirmed or corrected by the shift that best explains its pixels'
        brightness (:func:`matched_shift`), instead of by the median flow of the next frame
        under its mask.
    follow_memory : int
        Frames a pixel of a followed object's mask stays in it after its residual stopped
        marking it, carried by the object's motion and marked again
        where residual moving with the object returns (:func:`follow_objects`): a part that
        pauses (a dancer's leg, a rider's bike landing), or a flat inside without residual, stays
        the object's, so that its evidence is not a new object's; the box reported for it is that
        of the pixels its residual marks. 0 (the default): the mask is where the residual is,
        frame by frame.
    confirm : int
        Frames its residual must mark an object in after it is found before it is declared:
        k > 0 declares it once the residual has marked it in k more frames (a frame that does
        not mark it, a duplicated frame or a jerk, only waits; an object never marked again is
        forgotten after ``LOST_FRAMES`` unannounced); its box and mask are those it was found
        with, carried on by its motion since. 0: declared at once. ``True`` reads as 1 (in
        Python; a config file gives the number: ``confirm = true`` is refused, with its key).
    motion_change : float
        With ``confirm``: a found object is forgotten, unannounced, when its motion against the
        background's (the median flow over its mask minus the background's there) changes from
        one frame that marks it to the next by more than this share of the larger of the two
        (``|r_k - r_{k-1}| > max(motion_change max(|r_k|, |r_{k-1}|), σ)``, σ the flow
        residual's noise scale, below which a change is noise): an object moves by a warp
        of its own that persists from frame to frame (REFERENCE.md sec. 5's post-change model),
        the residual of a glint on water or of flicker points anywhere. ``inf``: no check.
    part_memory : int
        Frames a followed object's part zone (its box grown by PART_MARGIN of its size, where
        evidence is a part of it, not a new object) is remembered, carried with the object by
        its own motion: evidence where its parts reached in that time is its part too, when its
        mask has since shrunk to less (a dancer's leg that paused and swings out again), so
        that it is not declared again. 0: the zone of the present mask alone.
    colour_refinement : bool
        Refine a declared object's mask with colour (:func:`refine_with_colour`, GrabCut), where
        the object's colours tell it from its surroundings. It runs at declarations only.
    rng : int, Generator or None
        The seed of the background's robust fit (RANSAC on the flow, :func:`estimate_background`,
        and the epipole's with ``parallax``), drawn afresh each frame pair: an int makes every
        run of a video the same (0, the default); None draws from the operating system; a
        Generator gives the seed it draws (kept, so that the config stays a value).
    background_cells : int
        0 (the default): the background's motion is the homography. n > 0: plus the smooth field
        that the homography leaves over (:func:`background_field`, n cells along the longer
        side; what a ground plane's parallax or water the camera moves past adds).
    parallax : bool
        Plane + parallax (REFERENCE.md sec. 5b): where the homography's residual shows an
        epipole (:func:`fit_epipole`: a camera that translates, a scene with depth), the
        background's motion is the homography plus the smooth field it leaves over
        (``background_cells`` cells, PARALLAX_CELLS when that is 0) kept only along the epipolar
        lines (:func:`parallax_field`): a static point's parallax is explained, and a mover's
        motion across the lines stays evidence, however large the mover. Off by default.
    local_cells : int
        n > 0 (the default, LOCAL_CELLS): the brightness residual is normalised by the frame's
        noise scales and then by each place's own mean of it (:func:`local_scale`, n cells along
        the longer side; measured where the flow residual is within 3 noise scales): the
        pre-change density learned from the place's neighbours in this frame, where
        ``prechange_frames`` needs the place's past, which DAVIS's objects, moving from the
        first frame, do not leave. Fine gravel on the near ground of a moving camera, foliage
        and water have a heavier brightness residual than the frame's median pixel. 0: the
        frame's noise scales alone.
    group_by_motion : bool
        Group the regions that reach the threshold in the same frame by their motion too
        (:func:`group_parts`): pieces farther apart than their part zone are one object when
        both move clearly, alike, with the pixels between them and not those around them (a bus
        whose flat side leaves no residual between its front and back).
    merge_parts : bool
        A region reaching the threshold next to a followed object (within its size) that moves
        with it (:func:`same_motion`) is a part of that object: the object grows, nothing is
        declared.
    join_by_brightness : bool
        Where a region and a followed object have a gap between them, judge whether the gap
        moves with them (:func:`joined`, for ``merge_parts``) by its brightness where its
        texture can tell the two motions apart, by the flow only where it cannot: the flow's
        halo on flat ground moves with a mover, the ground does not.
    motion_segmentation : bool
        Cut a declared region down to the pixels its own motion explains better than the
        background does (:func:`segment_by_motion`), colour refinement starting from all of it.
        Off by default.
    split_movers : bool
        Declare apart the movers of one region that reaches the threshold (:func:`split_movers`:
        its pieces whose motions differ, or that a gap of background separates); the trails of
        movers passing each other join their evidence into one region. Off by default.
    split_by_brightness : bool
        Declare apart the pieces of a declared object's brightness-cut mask
        (``brightness_refinement``, :func:`refine_with_brightness`) that a gap of background
        separates, the gap judged by its brightness where its texture can tell the pieces'
        motion from the background's (:func:`split_movers`, :func:`joined`): movers side by side
        (a group walking together), whose flow's halo fills the gap and joins their evidence
        into one region, while the brightness does not blur. On CDnet highway it changes
        nothing: its cars merge while followed, not when declared.
    prechange_frames : int
        0 (the default): every scene point's residual has the variance the frame's noise scales
        give. n > 0: each scene point learns its own (:class:`PreChangeStatistics`, a memory of
        n frames), so that water, foliage and flicker stop accumulating evidence.

    Notes
    -----
    What the defaults rest on, as measured (the dev set: the 30 DAVIS 2016 train videos, DAVIS
    protocol, given as declared / mean delay / false alarms / others per video; CDnet highway
    and the synthetic suite as in benchmarks/RESULTS.md):

    ``threshold``: 5000 since 2026-12-18, measured against 2500 with everything else at its
    default: dev set 27/30 declared, delay 11.4, FA 64, FAR 0.70, 5.2 others per video against
    27/30, 12.1, 76, 0.74, 6.0; CDnet highway precision 0.94, recall 15/49 against 0.88, 14/49
    (10 000: 0.93, 13/49); the synthetic suite (benchmark sweep, all 48 videos) FAR 0.18,
    detection rate 0.83, delay 9.6 against 0.21, 0.83, 9.2.

    ``flow_method``: "opencv" (OpenCV's DIS, the same method at half the time) was measured on
    the dev set (2026-12-18): 23/30 declared, delay 19.1, FA 66, 6.8 others per video against
    27/30, 11.4, 58, 7.4 with "fast" (its first boxes at frame 1 are wider: flamingo IoU 0.43
    against 0.52, stroller 0.19 against 0.69, its flow's halo spreads further); CDnet highway
    precision 0.52, recall 13/49 against 0.66, 14/49. With its variational refinement at 2
    iterations, or without mean normalisation and spatial propagation, 6 of those videos scored
    alike. The settings below were chosen with "fast".

    ``working_width``: at 640 px the dev set lost 3 of its 27 declarations (2026-12-18: 24/30,
    delay 15.1, FA 68, 7.8 others per video; breakdance-flare, dog-agility and swing missed).
    It was 960 until 2026-12-25; 854 is the width the settings were chosen at (DAVIS's 480p
    frames are its 1080p footage downscaled), and it changes nothing at or below it. The
    benchmark's synthetic suite rendered at 1280x720 (speeds and set sizes x 1.5; 48 scenes,
    b = 5000) scored alike at both: FAR 0.25, detection rate 0.86, delay 9.1 (89 correct, 29
    false) at 854 against 0.24, 0.84, 9.9 (87, 27) at 960; the detector alone on the
    pipeline benchmark's 1280x720 scene ran at 23.1 frames/s against 18.1 (one thread).

    ``photometric``: On the benchmark's synthetic suite it took the detection rate from 0.75 to
    0.86 and the mean delay from 15.6 to 9.0 frames at b = 2500: dense flow underestimates slow,
    small objects.

    ``min_motion_support``: What it rejects: flow errors (DIS on the bare asphalt of DAVIS
    car-shadow at 15 px/frame: 8 of the 13 false alarms of the two DAVIS sequences, support
    below 0) and regions that move like the background (CDnet highway's leaves in the wind:
    false alarms 69 -> 7 from 0.5 to 5, their support 0 to 2). The objects of the synthetic
    suite score 8.8 or more.

    ``aperture_check``: Measured 2026-12-24 against off, everything else at its default: the dev
    set 27/30 declared, mean delay 12.3 either way, false alarms 25 against 30 (FAR 0.48 against
    0.53), 2.27 against 3.03 others per video (dog-agility's poles 8 -> 1, mallard-water's
    ripples 26 -> 21, rollerblade 4 -> 2, tennis' court lines 5 -> 4, scooter-gray's building
    columns 1 + 1 -> 0 + 1); CDnet highway and vtest.avi unchanged (still cameras: the same
    declarations); the synthetic suite's plane half FAR 0.00, rate 0.94, delay 8.1 against
    8.0, its realistic half 18 false alarms against 19 (FAR 0.33, rate 0.71, delay 14.5). On
    the dev set the masks of the 27 right declarations had a median coherence of 0.19 (90th
    percentile 0.37); the two above 0.6, drift-turn's car (0.83) and mallard-fly's flying duck
    (0.78), are blurred by their own motion, which runs along their edges (alignment 0.01 and
    0.32). Of the 66 "others" matched to their masks, 17 were one-dimensional and displaced
    along their gradient (at 0.5 and 0.7: 22; at 0.7 and 0.8: 11), and none of the right ones.
    Without the still-camera exception vtest.avi lost 5 of its 38 declarations, walkers among
    them: far away and side on, a walker's mask is its two vertical outlines (coherence 0.6-0.8,
    alignment 0.97); and CDnet highway fell from 18 to 17 of 49 cars (to 13 with the refused
    edges followed for as long as their residual marks them: a car refused once was never
    declared). Refused regions not followed at all (only their evidence spent): false alarms 31,
    2.47 others per video (scooter-gray's columns, refused, came back at once in other pieces,
    not all one-dimensional: 1 -> 4 false alarms). The thresholds (dev set, all 27 right ones
    kept in each): coherence 0.5, 25 false alarms and 2.10 others per video; alignment 0.5, 24
    and 2.13; both 0.5, 23 and 2.03; refused edges followed 10 frames, 25 and 2.23. 0.6 and 0.7
    stay: lucia's walker, right, is at coherence 0.41 with alignment 1.0 (a moving camera).

    ``parallax_check``: Measured 2026-12-24 against off, everything else at its default. OTB
    Car4 (659 frames, a car's camera following a car down a road, not in the dev set): 29
    declarations against 64, every one of them on static structure either way (lane dashes,
    a bridge's edges, pillars, road arrows, shadows). The dev set: the same 27 right
    declarations at the same frames (27/30, mean delay 12.3), 1.63 others per video against
    2.27 (mallard-water's water 21 -> 3, rollerblade's wall corner and grass 2 -> 1), false
    alarms 28 against 25 (mallard-water 1 -> 4: large water boxes that overlap the duck, which
    is never declared either way). CDnet highway, vtest.avi, DAVIS car-roundabout and
    car-shadow and the synthetic suite: the same declarations (no focus of expansion in view).
    Variants, measured along the way (Car4 declarations; dev set where said): a focus that
    must be surrounded by parallax in all four quadrants is never found on a road (its
    parallax is the lower half-turn); residuals on the lines counted from 2 noise scales
    instead of :func:`fit_epipole`'s 3: 21, dev set 1.60 others and 27 false alarms, but noise
    then spreads a mover's own focus over the view (the unit test's approaching disc); the
    across bound at one flow noise scale (5-6 px where the road's parallax sets it) instead of
    2.5 spreads refused the test's mover crossing the road; neighbours in a ring from a quarter
    of the region's size to its size (past its flow's halo): 54; no focus memory: 27 where 20 with it (2
    noise scales); the ring ratio at 4, 8 and 16 (an early form): 2.07, 1.97 and 1.97 others
    per video on the dev set.

    ``scene_change_ratio``: The per-frame noise scales themselves adapt to a cut (the flow's
    residual spread and σ_n both grow), so the residuals alone do not show one. The
    SETTLE_FRAMES frames after a scene change keep no evidence either: what caused it may still
    be under way (a fade, a cover sliding off the lens leaves a trail of uncovered scene that
    the previous frame did not show: 4 ghost declarations without it). Measured jumps: a
    synthetic cut 25.6, the return from a fade 16.6; the 5 DAVIS-train videos probed (bear,
    breakdance-flare, drift-turn, mallard-water, motocross-bumps) at most 4.4.

    ``scene_change_fraction``: A background pixel exceeds 0 with probability about 0.1 (noise);
    on 4 DAVIS-train videos probed (bear, dog-agility, drift-turn, mallard-water) the fraction
    was 0.09-0.13 in the median frame and 0.19 at most.

    ``brightness_refinement``: On the dev set (30 DAVIS-train videos, 2026-12-17) the first box
    of the annotated object had IoU >= 0.5 with its mask's box for 22 videos against 15 without
    (mean IoU 0.65 against 0.54), and the benchmark's dev-set numbers went from 21/30 declared,
    delay 22.9, FA 77, 6.7 others per video to 25/30, 13.0, 72, 6.7; CDnet highway recall 17/49
    -> 18/49, precision 0.71 -> 0.67; the synthetic suite's realistic half FAR 0.38 -> 0.33,
    detection rate 0.67 -> 0.71, delay 14.9 -> 13.1, its plane half 0.04 -> 0.06, 0.96 -> 0.94,
    4.5 -> 5.2.

    ``follow_by_brightness``: On since 2026-12-25, measured against off with everything else
    at its default: the dev set 27/30 declared, delay 12.3 either way, false alarms 16 against
    25 (FAR 0.37 against 0.48), 1.73 against 1.77 others per video, followed IoU 0.67 against
    0.60 (breakdance-flare's parts declared 5 -> 1 and its followed IoU 0.30 -> 0.69,
    mallard-fly 4 -> 1 and 0.20 -> 0.53, soccerball 0.41 -> 0.71; dance-jump's followed IoU
    0.70 -> 0.49, its others 6 -> 9); CDnet highway precision 0.92 against 0.95, recall 17/49
    either way, and its followed boxes 0.52 moving against 0.45, 6 % on empty ground against
    20 %, 21 % holding two or more cars against 29 %; the synthetic suite (48 videos) realistic
    half 16 false alarms against 18 (FAR 0.30 against 0.33), its plane half detection rate 0.96
    against 0.94 and delay 8.6 against 8.1; vtest.avi's followed boxes median area 4 428 px
    against 8 772, 90th percentile 11 854 against 20 902 (one box per walker where there was one
    over two and the ground between), but 81 declarations against 53: the fluttering barrier
    tape 31 times against 13 (its mask cut to the few pixels its own warp explains, it is lost
    and declared again, where a residual-grown blob stayed over it and was reported as an
    object). A patch moving 6 px/frame: IoU 0.74-0.83 with its box for 30 frames, against
    0.37-0.80 off. It costs time, though each cut works in its object's window
    (:func:`refine_window_with_brightness`): the pipeline at 1920x1080, one thread, 9.45 frames/s
    against 10.0 (3 passes interleaved). Off, as measured 2026-12-17, before the followed objects were
    matched by brightness and shared their pixels: on the dev set 24/30 declared, delay 15.8,
    FA 54, 7.4 others per video against 25/30, 13.0, 72, 6.7 off, and on vtest.avi 149
    declarations against 43 (slow walkers lost their masks and were declared again).

    ``follow_by_match``: The flow under a mask that also holds its object's trail and the flow's
    halo moves with the background; the mask falls behind and the object is declared again
    (DAVIS paragliding's pilot, 6 times); and on a shaking camera the next frame's flow is the
    wrong frame's motion. On the dev set (2026-12-17) 27/30 declared, delay 11.4, FA 58, 7.4
    others per video against 25/30, 13.0, 72, 6.7 off (breakdance-flare and dog-agility
    declared, paragliding's repeats 8 -> 2); CDnet highway recall 14/49, precision 0.66 against
    18/49, 0.67 (declarations a few frames apart match other cars); the synthetic suite's plane
    half FAR 0.06 -> 0.04, the rest unchanged. Matching a new declaration's shift too was
    measured and left out: 26/30, 11.2, 61, 9.0 others per video.

    ``follow_memory``: Off, as measured (2026-12-21), 6 against 0 with everything else at its
    default: dev set 26/30 declared, delay 12.3, FA 37, FAR 0.59, 3.2 others per video against
    27/30, 11.4, 65, 0.71, 5.6 (dog-agility's parts 10 -> 4, motocross-bumps' 3 -> 0 and its
    others 9 -> 3, mallard-water's others 62 -> 20, mallard-fly declared 20 frames sooner; swing
    missed: its first box, IoU 0.45 with an annotation that holds the swing's chains, is
    followed and never declared again, where without memory the rider was declared a second
    time at frame 13, IoU 0.67); CDnet highway precision 0.94, recall 14/49 against 0.91, 19/49
    (cars close behind one another in a lane, at its speed, renew a followed car's quiet pixels,
    and fewer are declared apart); the synthetic suite (48 videos, b = 5000) realistic half FAR
    0.33 against 0.35, its plane half 0.02 either way, detection rates and delays unchanged
    (0.96 / 6.1, 0.71 / 13.1). Quiet pixels renewed by any residual, not only by residual moving
    with the object, gave 1.9 others per video on the dev set, but one followed object over the
    whole water of mallard-water and over the road of CDnet highway (recall 9/49); quiet pixels
    never renewed gave 29 FA against 21 on twelve dev-set videos. Why it stays off, besides
    swing and the cars: a fast object's followed box grows behind it (a patch at 10 px/frame:
    IoU of its followed box with the patch at least 0.33 over 24 frames, mean 0.46, against
    0.45 and 0.60 without; ``test_followed_by_its_brightness_match_a_box_keeps_up_with_its_object``
    gates 0.4). Checking the quiet pixels by brightness against the background's warp (kept
    where their own warp explains frame t no worse) took that to 0.37 / 0.51 only, and was left
    out.

    ``confirm``: The evidence of a region reaches b in one frame or two (the median run of
    evidence under a declaration was 1 frame, for correct ones, false alarms and others alike,
    on 9 dev-set videos), so persistence over frames is what the threshold alone does not
    ask. Correct declarations on 10 dev-set videos were all followed 16 frames or more, while
    57 of 101 "others" were lost within 2 (water's glints, grass). 2, measured 2026-12-21
    against 0 (declared at once): the dev set 27/30 declared either way, mean delay 12.3 vs
    11.4 frames (every object 2 frames later, but swing and breakdance-flare sooner: their
    first declaration was a part, the confirmed box the whole), false alarms 46 vs 66 (FAR
    0.63 vs 0.71), 4.1 vs 5.3 others per video; CDnet highway precision 0.95 vs 0.91, 18 vs 19
    of 49 cars; the synthetic suite's plane half FAR 0.00 vs 0.02, detection rate 0.94 vs 0.96
    (the one object lost was declared in the video's last frame at 0), delay 8.0 vs 6.1, its
    realistic half FAR 0.35 and rate 0.71 either way, delay 14.5 vs 13.1. Dropping an object
    at the first frame that does not mark it did little better (FA 44, 3.9 others) and never
    declared an object that moves every other frame (a jerk, a duplicated frame). 1 lost
    swing (26/30; 25/30 on 2026-12-17), whose first right declaration came the frame before
    it was lost for a while; 3 lost swing and train (25/30, delay 16.5) for no fewer false
    alarms. A part found next to a pending object joins it and leaves it pending (until
    2026-12-21 it made the object followed but never declared).

    ``motion_change``: On the dev set (30 videos) the change of a confirmed object's relative
    motion between its two confirming frames, as a share of the larger motion, had a median of
    0.06 for correct declarations (90th percentile 0.33) against 0.44 for false alarms and for
    others alike. 1.0 (a change larger than the motion itself: a reversal, a jump), measured
    2026-12-21 against no check (``inf``): the dev set 27/30 declared, mean delay 12.3 either
    way, false alarms 39 vs 46 (FAR 0.59 vs 0.63; dog-agility's 7 -> 3), 3.7 vs 4.1 others per
    video (mallard-water's 43 -> 34, tennis' 8 -> 5); CDnet highway unchanged (precision 0.95,
    18 of 49 cars); the synthetic suite's plane half unchanged, its realistic half FAR 0.34 vs
    0.35, rate and delay unchanged. A change below the flow residual's noise scale never counts:
    without that floor an object whose mask is mostly its trail (its median flow near 0) was
    dropped (two movers side by side, one of them never declared); with none, 3.6 others.
    Stricter shares cost declarations: 0.7 gave 26/30, FA 35, 3.4 others; 0.5 26/30, FA 32, 3.3
    others (mallard-fly, whose only right declaration comes in its frame 58 with its motion
    hardly the background's, is lost). A pending object that fails the check and only waits
    instead of being forgotten kept more than half of what the check removes (at 0.5 without the
    floor: FA 39 against 30, 3.6 others against 2.6).

    ``part_memory``: 15, measured 2026-12-24 against 0 (the part zone of the present mask
    alone) with everything else at its default: the dev set 27/30 declared, mean delay 12.3
    either way, false alarms 30 vs 38 (FAR 0.53 vs 0.58; breakdance-flare's legs 9 -> 5 times,
    dog-agility 4 -> 2, bmx-bumps 3 -> 2, hockey 2 -> 1), 3.0 vs 3.7 others per video (horsejump-low's small
    boxes by the horse's legs 4 -> 0, mallard-water's ripples 34 -> 26); CDnet highway unchanged
    (precision 0.95, 18 of 49 cars); the synthetic suite unchanged (its plane half FAR 0.00,
    rate 0.94, delay 8.0; its realistic half 0.34, 0.71, 14.5). 25: the dev set 27 false
    alarms, 2.9 others, but CDnet highway 17/49 (a car close behind another in its lane waits
    longer); 10: 33 and 3.4, CDnet 18/49. The zones carried by the background's motion
    instead of the object's: 26 and 2.3 at 25 frames, but they streak behind a fast object and
    hide the next (the synthetic suite's realistic half: rate 0.69, delay 15.3; a fast, large
    object 12 frames later).

    ``colour_refinement``: The residual of a flat-coloured object marks little more than its
    edges: on the synthetic suite at b = 2500 the first boxes of such objects went from IoU
    0.42-0.72 to 0.80-0.98, the detection rate from 0.88 to 0.90 and the false-alarm rate from
    0.08 to 0.04 (with the 16 px border band of the time). The cars of DAVIS are grey on a grey
    road: they are left as their residual marks them.

    ``background_cells``: On the dev set (30 DAVIS-train videos, 2026-12-16) 8 cells gave 19/30
    declared, delay 28.9, FA 78, 7.2 others per video against 20/30, 24.1, 60, 4.9 without: the
    field absorbs large objects (bus, flamingo were missed), so it is off.

    ``parallax``: Off, as measured on the dev set (2026-12-18): 25/30 declared, delay 14.1, FA
    86, 8.0 others per video against 26/30, 11.5, 56, 7.5 without (bus missed: its pieces;
    bmx-bumps' others 11 -> 4, but more parts elsewhere); CDnet highway precision 0.69, recall
    14/49 against 0.66, 14/49. What DAVIS's parallax declares is compact (a rock, the near
    ground's gravel at the bottom edge, a pole): the field's 3 x 3 block medians leave it, as
    they leave a mover, and in two frames a compact structure's parallax along the epipolar line
    is a mover's motion along it (the synthetic structures of a tracking camera are still
    declared at frame 1: the strict xfail ``test_static_structure_in_parallax``).

    ``local_cells``: Measured alone (2026-12-18): CDnet highway precision 0.88, recall 14/49
    against 0.66, 14/49 without (17 declarations against 29: the swaying trees); on the dev set
    25/30 declared, delay 14.8, FA 71, 6.9 others per video against 26/30, 11.5, 56, 7.5 (hike 4
    -> 0 others, bear 11 -> 1; but bus broke into two pieces, which ``group_by_motion`` joins,
    and flamingo's first box is tighter: the water around it, no longer in it, gave 7 others).
    The flow residual scaled alike as well gave more pieces (on 8 videos 14.2 others per video
    against 11.0).

    ``group_by_motion``: With ``local_cells`` (the defaults, 2026-12-18): dev set 27/30
    declared, delay 12.1, FA 74, 5.7 others per video (76 and 6.0 once colour refinement stopped
    taking window-filling masks: mallard-water) against 25/30, 14.8, 71, 6.9 with
    ``local_cells`` alone and 26/30, 11.5, 56, 7.5 with neither (bus and dog-agility declared;
    motocross-bumps' rider, filling the view at the end, declared in 8 parts against 3); CDnet
    highway precision 0.88, recall 14/49 either way; the synthetic suite's plane half FAR 0.04,
    detection rate 0.94, delay 5.2 as with neither, its realistic half 0.36, 0.71, 13.1 against
    0.33, 0.71, 13.1. The motions compared are those of the regions' pixels that move against the
    background, not of all their pixels, trails and halos included:
    5.2 -> 5.0 others per video, FA 64 either way, CDnet the same (2026-12-18).

    ``merge_parts``: On the dev set, with the objects kept while lost (LOST_FRAMES) and the
    background field on, false alarms went from 178 to 78 and others from 22.6 to 7.2 per video;
    with this rule, the lost objects and the frame-calibrated photometric variance together, the
    synthetic suite's realistic half went from a false-alarm rate of 0.46 to 0.38 at the same
    detection rate. Its cost, measured after: on CDnet highway a car that follows another in its
    lane, within its size and with its motion, is taken for a part of it (recall 23/49 -> 12/49;
    precision 0.72 -> 0.67). Now the two must also be joined by pixels moving with them
    (:func:`joined`: the road between two cars moves like the background): CDnet highway recall
    17/49, precision 0.71; dev set 22/30 declared, delay 22.3, FA 73, 6.5 others per video,
    against 20/30, 24.1, 58, 4.9 by nearness alone (2026-12-16; mallard-water's ripples beside
    the duck are no longer its parts, 21 -> 51 others, and paragliding's pilot is declared apart
    from his wing). With followed objects that overlap merged only when they move alike (two
    movers crossing stay two): 21/30, 22.9, 77, 6.7; CDnet the same. Growing a followed mask
    only over pixels that move with it was measured too and left out: 20/30, delay 25.7, FA 76,
    6.6 others, CDnet 18/49, and vtest.avi's boxes no smaller (its walkers move at 0.5-1.5
    px/frame, within the flow's noise of each other).

    ``join_by_brightness``: Measured 2026-12-18 with everything else at its default: CDnet
    highway precision 0.91, object recall 19/49 (19/33 of the objects seen 10 frames or more)
    against 0.94, 15/49 (15/33) by the flow alone: the car in the next lane, or the next car in
    the lane, is no longer taken for a part of the one followed beside it through the halo
    between them. Dev set: 27/30 declared, delay 11.4, FA 65, 5.6 others per video against
    27/30, 11.4, 64, 5.0 (the others it adds are mallard-water's ripples, 47 -> 62; over the
    other 29 videos they went from 103 to 107, dance-jump's spectators 10 -> 13). The same
    judgement for grouping the regions of one frame too (``group_by_motion``): CDnet 0.92, 21/49,
    but on ten dev-set videos 13.2 others per video against 13.0, and 5.7 on all 30 with the
    pieces of one region (``split_movers``) judged so as well; left out, a candidate.

    ``motion_segmentation``: It fixed the too-large first boxes of motorbike, tennis and
    soccerball on the dev set but cut train, kite-walk and swing (parts that move apart): 20/30
    declared, delay 26.7, FA 52 against 20/30, 24.1, 60 without; and on the synthetic suite's
    plane half it took the false-alarm rate from 0.04 to 0.06 and the delay from 4.5 to 5.8.

    ``split_movers``: Off, as measured on the dev set (2026-12-16): 20/30 declared, delay 22.6,
    FA 85, 7.8 others per video on, against 20/30, 25.7, 76, 6.6 off (stroller and dog-agility
    declared right at their first frame, motorbike missed, more pieces of water and crowds
    declared); CDnet highway recall 18/49 either way.

    ``split_by_brightness``: On, measured 2026-12-25 against off, everything else at its
    default: the synthetic suite's realistic half FAR 0.22, detection rate 0.88, mean delay 7.9
    against 0.30, 0.71, 14.5 (its four "group of 3" scenes: 9 of 12 movers declared right,
    at their third frame, against none: one box over each group, a false alarm), its plane
    half unchanged (0.00, 0.96, 8.6); the dev set, CDnet highway and vtest.avi gave the same
    declarations, box for box. The pieces of one object are not split: on the dev set the
    gap between two pieces of one deforming object (a rhino, a dancer, a rider) had 40-60 %
    of its telling pixels moving with them (hence SPLIT_JOIN_FRACTION 0.2: the synthetic
    groups' gaps, 1-16 %), fragments smaller than SPLIT_MIN_SHARE of the largest piece went
    with it (and were 1-9 % of it on the dev set), and on vtest.avi the two halves of a
    walker whose colour-refined masks overlap, or whose legs lie in his box, are one (without
    those two rules: 82 declarations against 81, walkers declared twice). With the majority
    vote of ``join_by_brightness`` (0.5) and no size rule the dev set went from 16 false alarms
    to 41 (26/30 declared). Still one box: a group entering at the border band, whose cut
    by brightness is refused there (the realistic "pan, group of 3").

    ``prechange_frames``: Off, as measured (2026-12-16, n = 20): on the dev set 19/30 declared,
    delay 26.6, 78 false alarms, 8.1 others per video, against 22/30, 22.3, 73, 6.5 without
    (mallard-water's others went up, 51 -> 81: the water's evidence, lowered, broke into more
    regions; a mover crossing a point for 3 frames doubles its learned variance); on the
    synthetic water scenes (still and shaking camera, 3 seeds, 49 frames) 6 declarations against
    5. Every DAVIS object moves from the first frame, before anything is learned, and water
    declared at frame 2 cannot be learned away: what a point's own history can tell is not there
    yet.
    """

    threshold: float = 5000.0
    drift: float = 4.0
    saturation: float = 50.0
    min_area: int = 30
    flow_method: str = "fast"
    working_width: int | None = 854
    min_sigma: float = 0.3
    accumulate: bool = True
    photometric: bool = True
    photometric_drift: float = 2.0
    min_intensity_sigma: float = 1.0 / 255.0
    min_motion_support: float = 5.0
    aperture_check: bool = True
    parallax_check: bool = True
    scene_change_ratio: float = 8.0
    scene_change_fraction: float = 0.6
    background_cells: int = 0
    parallax: bool = False
    local_cells: int = LOCAL_CELLS
    group_by_motion: bool = True
    merge_parts: bool = True
    join_by_brightness: bool = True
    motion_segmentation: bool = False
    prechange_frames: int = 0
    split_movers: bool = False
    split_by_brightness: bool = True
    brightness_refinement: bool = True
    follow_by_brightness: bool = True
    follow_by_match: bool = True
    follow_memory: int = 0
    confirm: int = 2
    motion_change: float = 1.0
    part_memory: int = 15
    colour_refinement: bool = True
    rng: int | None = 0

    def __post_init__(self) -> None:
        if isinstance(self.rng, np.random.Generator):
            object.__setattr__(self, "rng", int(self.rng.integers(1 << 31)))  # the seed it draws, kept
        if self.rng is not None and (not isinstance(self.rng, (int, np.integer)) or isinstance(self.rng, bool) or self.rng < 0):
            raise TypeError(f"rng must be a non-negative int seed, a numpy Generator or None; got {self.rng!r}")
        for name in ("threshold", "drift", "saturation", "min_sigma", "photometric_drift", "min_intensity_sigma"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive; got {getattr(self, name)!r}")
        if not isinstance(self.min_motion_support, (int, float)) or np.isnan(self.min_motion_support):
            raise ValueError(f"min_motion_support must be a number (-inf: no check); got {self.min_motion_support!r}")
        if not (isinstance(self.scene_change_ratio, (int, float)) and self.scene_change_ratio > 1):
            raise ValueError(f"scene_change_ratio must be a number > 1 (inf: never); got {self.scene_change_ratio!r}")
        if not (isinstance(self.scene_change_fraction, (int, float)) and 0 < self.scene_change_fraction <= 1):
            raise ValueError(f"scene_change_fraction must be in (0, 1] (1: never); got {self.scene_change_fraction!r}")
        if not (isinstance(self.min_area, int) and self.min_area >= 1):
            raise ValueError(f"min_area must be a positive int; got {self.min_area!r}")
        if not (isinstance(self.background_cells, int) and self.background_cells >= 0):
            raise ValueError(f"background_cells must be an int >= 0 (0: the homography alone); got {self.background_cells!r}")
        if not (isinstance(self.local_cells, int) and not isinstance(self.local_cells, bool) and self.local_cells >= 0):
            raise ValueError(f"local_cells must be an int >= 0 (0: the frame's noise scales alone); got {self.local_cells!r}")
        if not (isinstance(self.prechange_frames, int) and (self.prechange_frames == 0 or self.prechange_frames > PreChangeStatistics.PRIOR_FRAMES)):
            raise ValueError(f"prechange_frames must be 0 (off) or an int > {PreChangeStatistics.PRIOR_FRAMES}; got {self.prechange_frames!r}")
        if not (isinstance(self.confirm, int) and self.confirm >= 0):
            raise ValueError(f"confirm must be an int >= 0 (frames its residual must mark a found object in before it is declared; 0: at once); got {self.confirm!r}")
        if not (isinstance(self.motion_change, (int, float)) and not isinstance(self.motion_change, bool) and self.motion_change > 0):
            raise ValueError(f"motion_change must be a number > 0 (inf: no check); got {self.motion_change!r}")
        if not (isinstance(self.part_memory, int) and not isinstance(self.part_memory, bool) and self.part_memory >= 0):
            raise ValueError(f"part_memory must be an int >= 0 (frames; 0: the present mask's part zone alone); got {self.part_memory!r}")
        if not (isinstance(self.follow_memory, int) and not isinstance(self.follow_memory, bool) and self.follow_memory >= 0):
            raise ValueError(f"follow_memory must be an int >= 0 (frames; 0: the mask is where the residual is); got {self.follow_memory!r}")
        if not (self.working_width is None or (isinstance(self.working_width, int) and self.working_width >= 32)):
            raise ValueError(f"working_width must be None (the full resolution) or an int >= 32 (px); got {self.working_width!r}")


def flow_options(method: str, width: int) -> dict[str, int]:
    """Options of :func:`kinetrack.flow.dense` for the detectors' flow ``method`` on frames
    ``width`` px wide: for "fast" (:func:`kinetrack.flow.dis`), the finest pyramid level at
    which the flow is estimated, level 2 (a quarter of the resolution, OpenCV's "FAST" preset)
    or finer where that level would be narrower than FLOW_GRID_MIN_PX, so that a DIS patch
    covers about as much of the view at every size (32 px of a 640 px frame; the detector's
    settings were chosen at 640-854 px). At level 2 a 320x240 frame's flow is an 80x60 grid of
    8 px patches, each a third of a car on CDnet highway, and the cars of adjacent lanes blur
    into one residual. Other methods: none.

    Examples
    --------
    >>> [flow_options("fast", w)["finest_scale"] for w in (854, 640, 320, 100)]
    [2, 2, 1, 0]
    >>> flow_options("opencv", 320)
    {}
    """
    if method != "fast":
        return {}
    scale = 2
    while scale > 0 and width / 2**scale < FLOW_GRID_MIN_PX:
        scale -= 1
    return {"finest_scale": scale}


def working_size(size: tuple[int, int], width: int | None) -> tuple[int, int]:
    """The ``(width, height)`` the detector works at for frames of ``size`` (width, height):
    ``size`` itself when it is no wider than ``width`` (or ``width`` is None), else ``width``
    wide with the aspect kept.

    Examples
    --------
    >>> working_size((1920, 1080), 960), working_size((854, 480), 960), working_size((1280, 720), None)
    ((960, 540), (854, 480), (1280, 720))
    >>> working_size((1280, 720), DetectorConfig.working_width)  # the default: DAVIS's width
    (854, 480)
    """
    w, h = size
    if width is None or w <= width:
        return w, h
    return width, max(round(h * width / w), 1)


@dataclass(frozen=True, kw_only=True)
class Declaration:
    """A moving object declared by the detector.

    Attributes
    ----------
    frame : int
        Declaration frame: the evidence up to this frame (flow into it included) reached the
        threshold; the mask and box are in this frame.
    change_frame : int
        Estimated frame at which the object started to move.
    box : ndarray, shape (4,)
        ``(x, y, w, h)`` in full-resolution pixels.
    mask : ndarray, shape (H, W), bool
        Full resolution.
    log_likelihood_ratio : float
        The region's log Lambda at declaration.
    """

    frame: int
    change_frame: int
    box: np.ndarray
    mask: np.ndarray
    log_likelihood_ratio: float


@dataclass
class _Pending:
    """A found object not yet declared (``DetectorConfig.confirm``): the Declaration it will
    make, its box as found before :func:`extend_to_border` (carried on, the box is extended
    where it is then, not where it was), the frames its residual has marked it in since, and
    its motion since (px, full resolution)."""

    declaration: Declaration
    box: np.ndarray
    frames: int = 0
    motion: np.ndarray = field(default_factory=lambda: np.zeros(2))
    relative: np.ndarray | None = None  # its motion against the background's when last marked (px per frame, working resolution)
    declares = True


@dataclass
class _Refused:
    """A region refused as a misplaced edge (``DetectorConfig.aperture_check``), followed
    unannounced for REFUSED_FRAMES frames so that its evidence is not found again at once (it
    comes back, refused or not, in other pieces); then forgotten."""

    frames_left: int = 0
    declares = False


@dataclass(frozen=True, kw_only=True)
class DetectorState:
    """What :meth:`MinimumDelayDetector.update` reports after a frame.

    Attributes
    ----------
    frame : int
        Index of the frame just given.
    background : BackgroundResult or None
        From the previous frame to this one, in full-resolution pixels (None for the first
        frame).
    candidates : int
        Candidate regions.
    max_log_likelihood_ratio : float
        Largest candidate log Lambda (0 when none).
    declarations : list of Declaration
        Objects declared at this frame.
    objects : ndarray, shape (K, 4)
        Boxes ``(x, y, w, h)`` (full resolution) of the declared objects the detector still
        follows in this frame by their residual, those declared now included: the
        measurements a tracker associates to its tracks. Those declared in this frame come
        last, in the order of ``declarations``. Objects kept while no residual marks them
        (``_regions.LOST_FRAMES``) are not listed: no box stays on empty background.
    unexplained : float
        Fraction of the view (the pixels also seen in the previous frame) whose per-pixel
        log-likelihood ratio is above 0: what the background model does not explain.
    scene_change : bool
        The frame is a scene change (``DetectorConfig.scene_change_ratio`` and
        ``scene_change_fraction``): the evidence and the followed objects were reset,
        nothing is declared at this frame nor in the SETTLE_FRAMES frames after it.
    """

    frame: int
    background: BackgroundResult | None
    candidates: int
    max_log_likelihood_ratio: float
    declarations: list[Declaration] = field(default_factory=list)
    objects: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    unexplained: float = 0.0
    scene_change: bool = False


@dataclass(frozen=True, kw_only=True)
class _Motion:
    """What one frame's motion step measured (working resolution): flow t-1 -> t, the
    background's homography and flow (``predicted``, H x W x 2), the flow residual's magnitude
    and noise scale ``sigma`` (px), the brightness residual of the background's warp, its squared
    gradient and its noise scale ``sigma_n``, and the warp's variance ``warp_variance`` (px²,
    :func:`warp_variance_scale`)."""

    gray: np.ndarray
    previous: np.ndarray
    flow: np.ndarray
    background: BackgroundResult
    predicted: np.ndarray
    residual: np.ndarray
    sigma: float
    field: np.ndarray | None = None  # the smooth field the homography leaves over, if fitted
    difference: np.ndarray | None = None  # None until :meth:`MinimumDelayDetector._with_brightness`
    gradient2: np.ndarray | None = None
    sigma_n: float = 0.0
    warp_variance: float = 0.0
    seconds: tuple[float, float] = (0.0, 0.0)  # the flow's and the background's time, added to the timings by the caller's thread


def _within_zone(part: np.ndarray, whole: np.ndarray) -> bool:
    """Whether mask ``part`` lies mostly in the part zone of mask ``whole``'s box
    (:func:`mostly_within`, :func:`part_zone`; both H x W, bool, not empty)."""
    ys, xs = np.nonzero(whole)
    zone = part_zone((int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1))
    ys, xs = np.nonzero(part)
    return mostly_within(xs, ys, zone)


class MinimumDelayDetector:
    """Declare each independently moving object as soon as the evidence reaches the threshold.

    Streaming: ``update(frame)`` per frame; memory holds the previous frame, the evidence map,
    its run-start map and the declared objects' masks, whatever the video's length.

    Parameters
    ----------
    config : DetectorConfig, optional
    ignore : ndarray, shape (H, W), bool, optional
        Where nothing is ever declared, in the frames' pixels (full resolution; a fixed place
        in the view, as security cameras mask a tree or a road): no evidence accumulates
        there, so a mover wholly inside is never declared and one that crosses out of it is
        declared from the evidence outside. Checked against the first frame's size.
    """

    def __init__(self, config: DetectorConfig | None = None, *, ignore: np.ndarray | None = None) -> None:
        self.config = DetectorConfig() if config is None else config
        if ignore is not None:
            ignore = np.asarray(ignore)
            if ignore.ndim != 2 or ignore.dtype != bool:
                raise ValueError(f"ignore must be a boolean array of shape (H, W); got {ignore.dtype} of shape {ignore.shape}")
        self._ignore_full = ignore
        self._ignore: np.ndarray | None = None  # at the working resolution
        self._frame = -1
        self._previous: np.ndarray | None = None
        self._before: np.ndarray | None = None  # the frame before the previous one: where the followed masks are
        self._evidence: np.ndarray | None = None
        self._start: np.ndarray | None = None
        self._declared: np.ndarray | None = None  # union of the declared objects' masks
        self._objects: list[FollowedObject] = []  # each declared object, followed
        self._kin = 0  # the last kin given to objects declared apart from one region (FollowedObject.kin)
        self._full_size: tuple[int, int] | None = None
        self._working_size: tuple[int, int] | None = None  # (width, height) the detector works at
        self._scale = 1.0  # full-resolution px per working px
        self._band = BORDER_MARGIN_PX  # the border band, working px
        self._area = 1.0  # full-resolution px per working px (area): log Lambda is a sum over full-resolution pixels
        self._min_area = self.config.min_area  # working px
        self._grid: np.ndarray | None = None  # each working pixel's (x, y)
        self._flow_options: dict[str, int] = {}  # of :func:`kinetrack.flow.dense` at the working size
        self._noise: deque[float] = deque(maxlen=NOISE_HISTORY)  # σ_n of the last frames of this scene
        self._settling = 0  # frames left after a scene change in which no evidence is kept
        self._prechange: PreChangeStatistics | None = None
        self._focus_of: tuple[_Motion, FocusOfExpansion | None] | None = None  # the last frame's focus of expansion (:meth:`_focus`)
        self._last_focus: tuple[int, FocusOfExpansion] | None = None  # the last one found, and its frame
        self.timings: dict[str, float] = {"flow": 0.0, "background": 0.0, "evidence": 0.0}
        """Seconds spent so far in each step of :meth:`update`, on whichever thread ran it (with
        ``upcoming``, flow and background run ahead on a worker: the steps' sum is then more
        than the time the frames took)."""
        self._worker: ThreadPoolExecutor | None = None  # measures the next frame pair's motion (``upcoming``)
        self._lookahead: tuple[np.ndarray, np.ndarray, Future] | None = None  # (the upcoming frame, its gray, its motion or flow to come)

    @property
    def _field_needs_objects(self) -> bool:
        """Whether the background's motion has a smooth field (``background_cells``,
        ``parallax``), fitted without the objects this frame ends up following: then only the
        flow of the next pair can be measured ahead."""
        return bool(self.config.background_cells or self.config.parallax)

    def _prepare(self, frame: np.ndarray) -> np.ndarray:
        image = check_image(frame, "frame")
        gray = to_gray(image)
        if image.dtype != np.uint8 and not np.isfinite(gray).all():  # named here, not as the flow's "image1" a stage later
            raise ValueError("frame contains NaN or inf; a floating-point frame holds values in [0, 1]")
        if self._full_size is None:
            self._full_size = (gray.shape[1], gray.shape[0])
            self._working_size = working_size(self._full_size, self.config.working_width)
            self._scale = self._full_size[0] / self._working_size[0]
            self._band = max(int(BORDER_MARGIN_PX / self._scale), 1)
            self._area = self._scale * self._scale
            self._min_area = max(round(self.config.min_area / self._area), 1)
            w, h = self._working_size
            self._flow_options = flow_options(self.config.flow_method, w)
            xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
            self._grid = np.stack([xs, ys], axis=-1)
            if self._ignore_full is not None:
                if self._ignore_full.shape != gray.shape:
                    raise ValueError(f"ignore must have the frames' shape {gray.shape}; got {self._ignore_full.shape}")
                self._ignore = cv2.resize(self._ignore_full.astype(np.uint8), self._working_size, interpolation=cv2.INTER_NEAREST).astype(bool)
        elif (gray.shape[1], gray.shape[0]) != self._full_size:
            raise ValueError(f"frame must be {self._full_size[0]}x{self._full_size[1]} like the first; got {gray.shape[1]}x{gray.shape[0]}")
        if self._working_size != self._full_size:
            gray = cv2.resize(gray, self._working_size, interpolation=cv2.INTER_AREA)
        return gray

    def _at_full_resolution(self, background: BackgroundResult) -> BackgroundResult:
        """The background's homography from working to full-resolution pixels: S H S^-1."""
        if self._scale == 1.0:
            return background
        S = np.diag([self._scale, self._scale, 1.0])
        H = S @ background.H @ np.diag([1.0 / self._scale, 1.0 / self._scale, 1.0])
        return BackgroundResult(H=H / H[2, 2], inlier_ratio=background.inlier_ratio, ok=background.ok, reason=background.reason)

    def _colour(self, frame: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """``frame`` as uint8 RGB at the working resolution ``shape`` (gray is repeated)."""
        colour = as_uint8(frame)
        if colour.ndim == 2:
            colour = np.repeat(colour[:, :, None], 3, axis=2)
        if colour.shape[:2] != shape:
            colour = cv2.resize(colour, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)
        return colour

    def update(self, frame: np.ndarray, *, elapsed: int = 1, upcoming: np.ndarray | None = None) -> DetectorState:
        """Process the next frame: its motion, the per-pixel evidence, its accumulation along
        the background's warps, the scene-change check, the followed objects, the declarations.

        Parameters
        ----------
        frame : ndarray, shape (H, W) or (H, W, 3)
            The same size as the first frame.
        elapsed : int
            Frames of the source since the frame given before (1, unless frames were dropped:
            a live stream read by a slower consumer): the detector's frame numbers (``frame``,
            ``change_frame`` of a declaration) count the source's frames from the first one
            given, so that a declaration's delay is in the stream's time. The evidence of a
            frame pair is the pair's, however far apart the two are.
        upcoming : ndarray, shape (H, W) or (H, W, 3), optional
            The frame the next call will give, where the caller already has it (a file read
            ahead): the motion from this frame to it (flow, background homography and the
            brightness residual of its warp; only the flow where ``background_cells`` or
            ``parallax`` is on, whose field needs the objects this frame ends up following) is
            computed on a worker thread while this one is processed, and the next call, given
            that same array, uses it. The outputs are those without it (DIS and OpenCV release
            the GIL: with two cores, DAVIS hike went from 14.8 to 24-25 frames/s, 2026-12-18). A
            next call given another array computes its motion itself.

        Returns
        -------
        DetectorState

        Raises
        ------
        ValueError
            If ``frame`` has another size than the first, or is floating point and holds NaN
            or inf (an ``upcoming`` frame that cannot be taken is not worked ahead: its own
            call raises).
        """
        if isinstance(elapsed, bool) or not isinstance(elapsed, (int, np.integer)) or elapsed < 1:
            raise ValueError(f"elapsed must be an integer >= 1 (source frames since the previous one); got {elapsed!r}")
        gray, computing = self._look_ahead(frame, upcoming)
        self._frame = 0 if self._previous is None else self._frame + int(elapsed)
        if self._previous is None:
            self._previous = gray
            self._evidence = np.zeros(gray.shape, np.float32)
            self._start = np.zeros(gray.shape, np.int32)
            self._declared = np.zeros(gray.shape, bool)
            if self.config.prechange_frames:
                expected = 2.0 + (1.0 if self.config.photometric else 0.0)  # chi-square means: flow 2, brightness 1
                self._prechange = PreChangeStatistics(gray.shape, expected, self.config.prechange_frames)
            return DetectorState(frame=self._frame, background=None, candidates=0, max_log_likelihood_ratio=0.0)
        if computing is not None and not self._field_needs_objects:
            motion = computing.result()
        else:
            motion = self._measure_motion(self._previous, gray, self._declared, computing)
        self.timings["flow"] += motion.seconds[0]
        self.timings["background"] += motion.seconds[1]
        t0 = time.perf_counter()
        llr, seen = self._pixel_evidence(motion)
        evidence, start = self._accumulate(motion, llr, seen)
        if self._ignore is not None:
            evidence[self._ignore] = 0.0  # nothing is declared there
        strong = llr > 0
        unexplained = float(strong[seen].mean()) if seen.any() else 1.0
        changed, reset = self._scene_change(motion.sigma_n, unexplained)
        if reset:
            self._before, self._previous = self._previous, gray
            self._last_focus = None  # a cut: the camera's motion before it says nothing of the new scene's
            self.timings["evidence"] += time.perf_counter() - t0
            return DetectorState(frame=self._frame, background=self._at_full_resolution(motion.background), candidates=0, max_log_likelihood_ratio=0.0, unexplained=unexplained, scene_change=changed)
        self._noise.append(motion.sigma_n)
        # follow each declared object by its own flow; its evidence is not a new candidate (an
        # object next to it still is). Objects live in their bounding boxes, so following costs
        # their area, not the frame's.
        self._objects, declared, inside = follow_objects(self._objects, motion.flow, strong, self._min_area, motion.predicted, (self._before, motion.previous, motion.sigma_n) if self.config.follow_by_match and self._before is not None else None, self.config.follow_memory, self.config.part_memory)
        if self.config.follow_by_brightness and self._objects:
            declared, inside = self._sharpen_followed(motion)
        self._forget_refused()
        confirmed = []
        if self.config.confirm:
            confirmed = self._confirm(motion)
        self._declared = declared
        evidence[declared] = 0.0  # a declared object's pixels are explained: no new evidence
        self._before, self._previous = self._previous, gray
        found = [(self._area * float(evidence[y0:y1, x0:x1][region].sum()), x0, y0, x1, y1, region) for x0, y0, x1, y1, region in candidate_regions(evidence > 0, declared, inside, self._min_area, evidence)]
        declarations = confirmed + self._declare(frame, motion, found, evidence, start, strong)
        objects = reported_boxes(self._objects, self._scale, self._full_size)
        self.timings["evidence"] += time.perf_counter() - t0
        best = max((f[0] for f in found), default=0.0)
        return DetectorState(frame=self._frame, background=self._at_full_resolution(motion.background), candidates=len(found), max_log_likelihood_ratio=best, declarations=declarations, objects=objects, unexplained=unexplained)

    def _look_ahead(self, frame: np.ndarray, upcoming: np.ndarray | None) -> tuple[np.ndarray, Future | None]:
        """This frame at the working resolution and the motion to it that the worker thread
        computes (None: not computed ahead, ``frame`` is not the one given as ``upcoming``
        before); with ``upcoming``, its motion from this frame is submitted to the worker."""
        ahead, self._lookahead = self._lookahead, None
        if ahead is not None and ahead[0] is frame:
            gray, computing = ahead[1], ahead[2]
        else:
            gray, computing = self._prepare(frame), None
        if upcoming is not None:
            try:
                following = self._prepare(upcoming)
            except (TypeError, ValueError):  # the frame's own call raises it, once this one is processed
                return gray, computing
            if self._worker is None:
                self._worker = ThreadPoolExecutor(1, thread_name_prefix="kinetrack flow")
            if self._field_needs_objects:  # only the flow goes ahead
                job = self._worker.submit(dense, gray, following, method=self.config.flow_method, **self._flow_options)
            else:
                job = self._worker.submit(self._measure_motion, gray, following, None, None)
            self._lookahead = (upcoming, following, job)
        return gray, computing

    def _forget_refused(self) -> None:
        """Count down the frames of the refused edges followed unannounced; forget those
        whose time is up."""
        kept = []
        for obj in self._objects:
            if obj.pending is not None and not obj.pending.declares:
                obj.pending.frames_left -= 1
                if obj.pending.frames_left <= 0:
                    continue
            kept.append(obj)
        self._objects = kept

    def _confirm(self, m: _Motion) -> list[Declaration]:
        """Declare the found objects that their residual has marked in ``DetectorConfig.confirm``
        frames since, moved to the end of the followed objects in that order; a frame that
        does not mark one only waits (the object is forgotten, unannounced, if it is never
        marked again: a moment's flicker of water, a flow error). Returns the declarations."""
        d = self._scale
        kept, confirmed, declarations = [], [], []
        for obj in self._objects:
            pending = obj.pending
            if pending is None:
                kept.append(obj)
                continue
            if not pending.declares:  # a refused edge (:meth:`_forget_refused`)
                kept.append(obj)
                continue
            pending.motion = pending.motion + obj.moved * d  # what carried its mask into this frame
            if obj.lost:
                kept.append(obj)  # not marked in this frame: the count waits (a duplicated frame, a jerk)
                continue
            relative, last = self._relative_motion(obj, m), pending.relative
            pending.relative = relative
            if last is not None and np.hypot(*(relative - last)) > max(self.config.motion_change * max(np.hypot(*relative), np.hypot(*last)), m.sigma):
                continue  # no motion of its own: a glint on water, flicker (forgotten, unannounced)
            pending.frames += 1
            if pending.frames < self.config.confirm:
                kept.append(obj)
                continue
            obj.pending = None
            # its refined mask as found, carried on by its motion since (the followed mask is
            # its residual's, halo and all)
            found, motion = pending.declaration, pending.motion
            box = extend_to_border(pending.box + np.array([motion[0], motion[1], 0.0, 0.0]), self._full_size)
            # ... and on to the edge where the followed mask still reaches the band (an object
            # still entering the view)
            x0, y0, x1, y1 = box[0], box[1], box[0] + box[2], box[1] + box[3]
            edge = extend_to_border(obj.box(d), self._full_size)
            width, height = self._full_size
            x0, y0 = (0.0 if edge[0] == 0.0 else x0), (0.0 if edge[1] == 0.0 else y0)
            x1, y1 = (float(width) if edge[0] + edge[2] >= width else x1), (float(height) if edge[1] + edge[3] >= height else y1)
            confirmed.append(obj)
            declarations.append(Declaration(frame=self._frame, change_frame=found.change_frame, box=np.array([x0, y0, x1 - x0, y1 - y0]), mask=shifted(found.mask, motion), log_likelihood_ratio=found.log_likelihood_ratio))
        self._objects = kept + confirmed  # the same objects: their masks and boxes stand
        return declarations

    def _misplaced_edge(self, here: np.ndarray, now: np.ndarray, shift: np.ndarray, m: _Motion) -> bool:
        """Whether a region about to be declared (its mask ``here`` in frame t, ``now`` in
        frame t-1, moving by ``shift``) is a one-dimensional structure displaced along its
        gradient (``DetectorConfig.aperture_check``) while the camera moves: the background's
        motion (its median over the view, sampled every GRID_STEP px) above the flow's accuracy
        ``min_sigma``. A still camera misplaces no edge: there a pole-like region that moves is
        a mover (vtest.avi's walkers, side on, far away)."""
        if not here.any() or not now.any():
            return False
        sample = m.predicted[::GRID_STEP, ::GRID_STEP]
        if float(np.median(np.hypot(sample[..., 0], sample[..., 1]))) <= self.config.min_sigma:
            return False
        relative = shift - np.median(m.predicted[now], axis=0)
        coherence, alignment = normal_motion(here, m.gray, relative)
        return coherence >= APERTURE_COHERENCE and alignment >= APERTURE_ALIGNMENT

    def _focus(self, m: _Motion) -> FocusOfExpansion | None:
        """This frame's focus of expansion (:func:`focus_of_expansion`, computed once a frame)
        from the homography's residuals on the GRID_STEP grid inside the border band, the
        followed objects and the evidence's candidates left out."""
        if self._focus_of is not None and self._focus_of[0] is m:
            return self._focus_of[1]
        points, residuals, sigma = self._residual_samples(m.flow - m.predicted, m.predicted, self._declared | (self._evidence > 0))
        focus = None
        if len(points) >= 8:
            focus = focus_of_expansion(points, residuals, sigma, m.gray.shape[::-1], rng=self.config.rng)
        if focus is not None:
            self._last_focus = (self._frame, focus)
        elif self._last_focus is not None and self._frame - self._last_focus[0] <= FOCUS_MEMORY:
            focus = self._last_focus[1]  # the camera still moves along its axis: its focus moves slowly
        self._focus_of = (m, focus)
        return focus

    def _static_parallax(self, now: np.ndarray, m: _Motion) -> bool:
        """Whether a region about to be declared (its mask ``now`` in frame t-1) moves as a
        static point's parallax under a camera moving along its axis
        (``DetectorConfig.parallax_check``): its median residual along the line from the
        frame's focus of expansion (:meth:`_focus`), with the sign of the median parallax
        (along the same lines) of the background within a quarter of its size around it and
        no more than PARALLAX_RING_RATIO times it."""
        focus = self._focus(m)
        if focus is None:
            return False
        ys, xs = np.nonzero(now)
        if len(ys) == 0:
            return False
        residual = np.median(m.flow[ys, xs] - m.predicted[ys, xs], axis=0)
        centre = np.array([xs.mean(), ys.mean()]) + np.median(m.predicted[ys, xs], axis=0)
        direction = centre - focus.point
        direction = direction / max(float(np.hypot(*direction)), 1e-9)
        along = float(residual @ direction)
        across = float(residual[0] * direction[1] - residual[1] * direction[0])
        if abs(across) > max(PARALLAX_ACROSS_SPREADS * focus.across, PARALLAX_ACROSS * float(np.hypot(*residual))):
            return False
        # the background around it, within a quarter of its size (a k x k dilation), every 4 px
        h, w = now.shape
        k = max(3, int(max(xs.max() - xs.min(), ys.max() - ys.min()) + 1) // 2) | 1
        x0, y0, x1, y1 = max(int(xs.min()) - k, 0), max(int(ys.min()) - k, 0), min(int(xs.max()) + k + 1, w), min(int(ys.max()) + k + 1, h)
        window = now[y0:y1, x0:x1].astype(np.uint8)
        ring = cv2.dilate(window, np.ones((k, k), np.uint8)).astype(bool) & ~now[y0:y1, x0:x1] & ~self._declared[y0:y1, x0:x1]
        ry, rx = np.nonzero(ring[::4, ::4])
        if len(ry) < 10:
            return False
        ry, rx = ry * 4 + y0, rx * 4 + x0
        around = (m.flow[ry, rx] - m.predicted[ry, rx]).astype(np.float64)
        offsets = np.column_stack([rx, ry]) + m.predicted[ry, rx] - focus.point
        offsets /= np.maximum(np.hypot(offsets[:, 0], offsets[:, 1]), 1e-9)[:, None]
        ring_along = float(np.median((around * offsets).sum(axis=1)))
        return ring_along * along > 0 and abs(along) <= PARALLAX_RING_RATIO * abs(ring_along)

    def _relative_motion(self, obj: FollowedObject, m: _Motion) -> np.ndarray:
        """A followed object's motion against the background's: the median of the flow minus
        that of the background's flow over its mask."""
        h, w = m.predicted.shape[:2]
        ys, xs = np.nonzero(obj.mask)
        ys, xs = np.clip(ys + obj.y0, 0, h - 1), np.clip(xs + obj.x0, 0, w - 1)
        return np.median(m.flow[ys, xs], axis=0).astype(np.float64) - np.median(m.predicted[ys, xs], axis=0)

    def _sharpen_followed(self, m: _Motion) -> tuple[np.ndarray, np.ndarray]:
        """Cut each followed object's mask, as its residual carried it into this frame, down to
        the pixels its own warp explains by brightness (:func:`refine_window_with_brightness`): the
        trail and the flow's halo that its residual also marks would otherwise stay in its mask,
        and drag its median flow, its motion, towards the background's. Returns the union of
        the masks and where the objects' boxes are (:func:`inside_objects`)."""
        shape = m.gray.shape
        h, w = shape
        for k, obj in enumerate(self._objects):
            if obj.lost:
                continue
            found = refine_window_with_brightness(obj.mask, obj.x0, obj.y0, obj.shift, m.gray, m.previous, m.difference, m.gradient2, m.sigma_n, m.warp_variance, self._min_area, self._band)
            if found is None:
                continue
            sharp, x0, y0 = found  # in frame t: back where the mask is, by its shift (the view clips it)
            dx, dy = (int(v) for v in np.rint(-obj.shift))
            x0, y0 = x0 + dx, y0 + dy
            now = sharp[max(-y0, 0) : h - y0, max(-x0, 0) : w - x0]
            if not now.any() or now.sum() < self._min_area:
                continue
            sharpened = FollowedObject.tight(now, max(x0, 0), max(y0, 0))
            sharpened.shift, sharpened.pending, sharpened.moved, sharpened.zones, sharpened.kin = obj.shift, obj.pending, obj.moved, obj.zones, obj.kin
            self._objects[k] = sharpened
        declared = np.zeros(shape, bool)
        for obj in self._objects:
            obj.paste(declared)
        return declared, inside_objects(self._objects, shape)

    def _measure_motion(self, previous: np.ndarray, gray: np.ndarray, declared: np.ndarray | None, ahead: Future | None = None) -> _Motion:
        """Flow from the ``previous`` frame, the background's homography and the flow it
        predicts (with the smooth field the homography leaves over, the ``declared`` objects
        left out of it; None where no field is fitted), the flow residual's noise scale, and the
        brightness residual of the background's warp; the flow is ``ahead``'s where a worker
        thread computes it. Reads nothing of the detector's state but its pixel grid and writes
        none (its timings travel in the result, added by :meth:`update`): without a field the
        worker runs it for the next frame pair (``update(upcoming=)``) while the caller's thread
        does the rest of this frame's work. The brightness residual is the worker's too since
        the flow got faster (2026-12-21, 640x480, one thread: flow 9 ms, homography and noise
        scales 6, brightness 4, evidence 11, outputs and the rest 6: two threads went from 35.5
        to 39-40 frames/s with it on the worker)."""
        config = self.config
        t0 = time.perf_counter()
        flow = dense(previous, gray, method=config.flow_method, **self._flow_options) if ahead is None else ahead.result()
        t1 = time.perf_counter()
        background = estimate_background(previous, flow, rng=config.rng)
        h, w = gray.shape
        grid = self._grid
        predicted = cv2.perspectiveTransform(grid.reshape(-1, 1, 2), background.H).reshape(h, w, 2) - grid
        field = None
        if self._field_needs_objects:
            leftover = flow - predicted
            field = background_field(leftover, declared, config.background_cells or PARALLAX_CELLS, config.min_sigma)
            if field is not None and config.parallax:
                field = self._parallax(field, leftover, predicted, declared)
        if field is not None:
            predicted = predicted + field
        against = flow - predicted
        residual = np.sqrt(against[..., 0] * against[..., 0] + against[..., 1] * against[..., 1])  # |flow - predicted|, 6x faster than np.linalg.norm
        # noise scale of the background-only residual: a Rayleigh's median is 1.1774 sigma and
        # its 90 % quantile 2.146 sigma; the larger of the two, so that a background whose
        # residual has a heavy tail (parallax, flow errors at edges) is not scored as motion
        q50, q90 = select_quantiles(residual, (0.5, 0.9))
        sigma = max(float(q50) / 1.1774, float(q90) / 2.146, config.min_sigma)
        seconds = (t1 - t0, time.perf_counter() - t1)
        motion = _Motion(gray=gray, previous=previous, flow=flow, background=background, predicted=predicted, residual=residual, sigma=sigma, field=field, seconds=seconds)
        return self._with_brightness(motion)

    def _with_brightness(self, m: _Motion) -> _Motion:
        """``m`` with the brightness residual of the background's warp, its squared gradient,
        noise scale and the warp's variance (its time added to the background's in
        ``m.seconds``: it may run on the worker thread, which writes nothing of ``self``)."""
        t0 = time.perf_counter()
        difference, gradient2, sigma_n = brightness_difference(m.gray, m.previous, m.background.H, self.config.min_intensity_sigma, m.field)
        warp_variance = m.sigma * m.sigma * warp_variance_scale(difference, gradient2, sigma_n, m.sigma)
        seconds = (m.seconds[0], m.seconds[1] + time.perf_counter() - t0)
        return dataclasses.replace(m, difference=difference, gradient2=gradient2, sigma_n=sigma_n, warp_variance=warp_variance, seconds=seconds)

    def _parallax(self, field: np.ndarray, vectors: np.ndarray, predicted: np.ndarray, declared: np.ndarray) -> np.ndarray | None:
        """The smooth ``field`` along the epipolar lines of the epipole that the homography's
        residual ``vectors`` show (sampled every GRID_STEP px inside the border band, the
        ``declared`` objects left out), or None when they show none."""
        points, residuals, sigma = self._residual_samples(vectors, predicted, declared)
        if len(residuals) < 8:
            return None
        epipole = fit_epipole(points, residuals, sigma, rng=self.config.rng)
        if epipole is None:
            return None
        return parallax_field(field, epipole, self._grid + predicted)

    def _residual_samples(self, vectors: np.ndarray, predicted: np.ndarray, exclude: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """The homography's residual ``vectors`` sampled every GRID_STEP px inside the border
        band, where ``exclude`` is False: where each sample is in frame t (``H(x)``, the
        epipole's frame), its residual, and their noise scale (a Rayleigh's median, at least
        ``min_sigma``; ``min_sigma`` when there are none)."""
        b = max(self._band, GRID_STEP // 2)
        sample = (slice(b, -b, GRID_STEP), slice(b, -b, GRID_STEP))
        keep = ~exclude[sample]
        residuals = vectors[sample][keep]
        points = (self._grid + predicted)[sample][keep]
        length = np.hypot(residuals[:, 0], residuals[:, 1])
        sigma = max(float(np.median(length)) / 1.1774, self.config.min_sigma) if len(length) else self.config.min_sigma
        return points, residuals, sigma

    def _pixel_evidence(self, m: _Motion) -> tuple[np.ndarray, np.ndarray]:
        """The per-pixel log-likelihood ratio of "moving" against "background" in frame t's
        pixels (the flow residual's plus the brightness residual's, each scene point's own
        pre-change variance dividing them when ``prechange_frames`` is on, each place's
        brightness noise dividing the latter when ``local_cells`` is), and where frame t-1
        also saw the scene, well inside its view."""
        config = self.config
        h, w = m.gray.shape
        b = self._band
        normalised = np.minimum((m.residual / m.sigma) ** 2, config.saturation)
        # near the border, flow patches see past the image and points enter or leave the view
        normalised[:b], normalised[-b:], normalised[:, :b], normalised[:, -b:] = 0, 0, 0, 0
        # the residual of flow t-1 -> t lives in frame t-1's pixels: move it to frame t
        H = m.background.H
        normalised_t = cv2.warpPerspective(normalised.astype(np.float32), H, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)
        seen = cv2.warpPerspective(np.ones((h, w), np.uint8), H, (w, h), flags=cv2.INTER_NEAREST, borderValue=0)
        seen = cv2.erode(seen, np.ones((2 * b + 1, 2 * b + 1), np.uint8)).astype(bool)
        photometric = 0.0
        if config.photometric:
            photometric = photometric_residual(m.difference, m.gradient2, m.sigma_n, m.warp_variance, config.saturation, b)
        if config.local_cells and config.photometric:
            # each place's own pre-change mean of the brightness residual (chi-square, 1 dof),
            # from its neighbours where the flow calls them background (within 3 noise scales)
            exclude = ~seen | self._declared | (normalised_t > 9.0)
            photometric = photometric / local_scale(photometric, 1.0, config.local_cells, exclude)
        if self._prechange is None:
            llr = normalised_t - config.drift
            if config.photometric:
                llr += photometric - config.photometric_drift
            return llr, seen
        # each scene point's own pre-change variance: y (before the drifts) scaled by it
        y = normalised_t + photometric
        self._prechange.carry(H, seen)
        llr = self._prechange.normalise(y) - (config.drift + (config.photometric_drift if config.photometric else 0.0))
        self._prechange.learn(y, self._declared)
        return llr, seen

    def _accumulate(self, m: _Motion, llr: np.ndarray, seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """CUSUM per scene point, ``W_t = max(0, W_{t-1} + llr)``, the previous evidence and run
        starts carried into frame t along the background warp; the evidence and run starts are
        also kept in ``self``."""
        h, w = llr.shape
        H = m.background.H
        b = self._band
        carried = cv2.warpPerspective(self._evidence, H, (w, h), flags=cv2.INTER_LINEAR)
        start = cv2.warpPerspective(self._start.astype(np.float32), H, (w, h), flags=cv2.INTER_NEAREST).astype(np.int32)
        if not self.config.accumulate:
            carried = np.zeros_like(carried)  # the single-frame baseline: no memory
        evidence = carried + llr
        evidence[~seen] = 0.0
        # nor is evidence kept in the border band: there it could only have been carried in, by
        # scene points (or an object) leaving the view
        evidence[:b], evidence[-b:], evidence[:, :b], evidence[:, -b:] = 0, 0, 0, 0
        restart = evidence <= 0
        evidence[restart] = 0.0
        start[restart] = self._frame
        self._evidence, self._start = evidence, start
        return evidence, start

    def _scene_change(self, sigma_n: float, unexplained: float) -> tuple[bool, bool]:
        """Whether this frame is a scene change, and whether it or one of the SETTLE_FRAMES
        after one resets the evidence, run starts and followed objects (a cut, a flash, the lens covered:
        the background model explains nothing, and nothing of the evidence so far is about this
        scene; nor of the next few frames, while what caused it ends and the new scene's noise
        is learned)."""
        config = self.config
        jump = len(self._noise) >= 3 and sigma_n > config.scene_change_ratio * float(np.median(self._noise))
        changed = jump or unexplained > config.scene_change_fraction
        if changed:
            self._noise.clear()
            self._settling = SETTLE_FRAMES
        elif self._settling:
            self._settling -= 1
            self._noise.append(sigma_n)
        if not (changed or self._settling):
            return False, False
        shape = self._evidence.shape
        self._evidence = np.zeros(shape, np.float32)
        self._start = np.full(shape, self._frame, np.int32)
        self._objects, self._declared = [], np.zeros(shape, bool)
        if self._prechange is not None:  # nothing learned of the last scene holds in this one
            self._prechange = PreChangeStatistics(shape, self._prechange.expected, self._prechange.frames)
        return changed, True

    def _declare(self, frame: np.ndarray, m: _Motion, found: list, evidence: np.ndarray, start: np.ndarray, strong: np.ndarray) -> list[Declaration]:
        """Declare the candidate regions that reached the threshold, grouped into objects
        (:func:`group_parts`), unless their own motion does not explain the brightness
        (``min_motion_support``), they are leaving the view, or they move with a followed
        object next to them (its part: it grows). Each declared object's mask is refined with
        colour and followed from now on; the evidence of every group is spent."""
        config = self.config
        h, w = m.gray.shape
        declarations = []
        colour = functools.cache(lambda: self._colour(frame, (h, w)))  # at the working resolution, once per frame
        for group in group_parts(sorted((f for f in found if f[0] >= config.threshold), key=lambda f: -f[0]), (h, w), (m.flow, m.predicted, m.sigma) if config.group_by_motion else None):
            # the evidence regions also hold the trail of scene points the object crossed;
            # where it is now is where the residual of this frame is high
            now = np.zeros((h, w), bool)
            trail = np.zeros((h, w), bool)
            for _, x0, y0, x1, y1, region in group:
                current = region & strong[y0:y1, x0:x1]
                now[y0:y1, x0:x1] |= current if current.sum() >= self._min_area else region
                trail[y0:y1, x0:x1] |= region
                evidence[y0:y1, x0:x1][region] = 0.0  # the evidence is spent on this declaration, trail included
            score = float(sum(f[0] for f in group))
            movers = split_movers(now, m.flow, m.predicted, m.sigma, self._min_area) if config.split_movers else [now]
            for mover in movers:
                declarations += self._declare_one(colour, m, mover, trail, start, score)
        return declarations

    def _declare_one(self, colour, m: _Motion, now: np.ndarray, trail: np.ndarray, start: np.ndarray, score: float) -> list[Declaration]:
        """Declare one mover (its mask ``now`` in the evidence's frame; ``colour()`` gives the
        frame in colour), unless its own motion does not explain the brightness, it is leaving
        the view, or it is a part of a followed object; refine its mask with colour and follow
        it from now on. With ``split_by_brightness``, the pieces of its brightness-cut mask that
        a gap of background separates are declared apart (:func:`split_movers`). Returns the
        declarations made now (none while ``confirm`` holds them)."""
        config = self.config
        band = self._band
        seed = now  # what the evidence marks: the seed of colour refinement
        if config.motion_segmentation:
            now, shift = segment_by_motion(now, m.flow, m.predicted, m.sigma, self._min_area)
        else:
            shift = np.median(m.flow[now], axis=0)
        support = motion_support(now, shift, m.gray, m.previous, m.difference, m.sigma_n)
        if support < config.min_motion_support:
            return []  # a flow error, not a moving object: its evidence is spent all the same
        if leaving_view(now, shift, band):
            return []  # on its way out of the view at the band: there is nothing left to follow
        brightness = (m.gray, m.previous, m.difference, m.sigma_n) if config.join_by_brightness else None
        part = same_motion(now, shift, self._objects, m.flow, m.predicted, m.sigma, brightness) if config.merge_parts else None
        if part is not None:  # a part of a followed object that its mask did not hold: it grows
            pending = self._objects[part].pending  # still to be confirmed, if it was
            self._objects[part] = union(self._objects[part], FollowedObject.tight(now, 0, 0))
            self._objects[part].lost, self._objects[part].pending = 0, pending
            self._objects[part].paste(self._declared)
            return []
        here, seed = shifted(now, shift), shifted(seed, shift)  # in frame t
        if config.brightness_refinement:
            sharp = refine_with_brightness(now, shift, m.gray, m.previous, m.difference, m.gradient2, m.sigma_n, m.warp_variance, self._min_area, band)
            if sharp is not None:  # where the object is in frame t, without the flow's halo
                if config.split_by_brightness:
                    pieces = split_movers(sharp, m.flow, m.predicted, m.sigma, self._min_area, (m.gray, m.previous, m.difference, m.sigma_n), growth=1, neck=SPLIT_NECK_PX, fraction=SPLIT_JOIN_FRACTION, min_share=SPLIT_MIN_SHARE)
                    movers = self._apart(colour, m, pieces) if len(pieces) > 1 else []
                    if len(movers) > 1:  # movers side by side, a gap of background between them
                        self._kin += 1
                        out = [self._declare_refined(m, now_k, here_k, shift_k, trail, start, score, self._kin) for now_k, here_k, shift_k in movers]
                        return [d for d in out if d is not None]
                here = seed = sharp
                now = shifted(sharp, -shift)
        now, here = self._with_colour(colour, now, here, seed, shift)
        declaration = self._declare_refined(m, now, here, shift, trail, start, score)
        return [] if declaration is None else [declaration]

    def _apart(self, colour, m: _Motion, pieces: list[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The movers of the ``pieces`` of one brightness-cut mask (frame t) that a gap of
        background separates, each as its mask in the evidence's frame and in frame t, refined
        with colour, and its motion (its median flow): pieces whose refined masks overlap by
        more than MERGE_OVERLAP of the smaller, or one of which lies mostly in the other's part
        zone (:func:`part_zone`), are one mover again (the parts of one walker, which colour
        joins across the gap that their brightness left between them, or his legs within his
        box)."""
        refined = []
        for piece in pieces:
            own = np.median(m.flow[piece], axis=0)
            now, here = self._with_colour(colour, shifted(piece, -own), piece, piece, own)
            refined.append([now, here, own, int(here.sum())])
        merged = True
        while merged and len(refined) > 1:
            merged = False
            for i in range(len(refined)):
                for j in range(i + 1, len(refined)):
                    a, b = refined[i], refined[j]
                    if int((a[1] & b[1]).sum()) > MERGE_OVERLAP * min(a[3], b[3]) or _within_zone(a[1], b[1]) or _within_zone(b[1], a[1]):
                        here = a[1] | b[1]
                        own = (a[3] * a[2] + b[3] * b[2]) / (a[3] + b[3])
                        refined[i] = [a[0] | b[0], here, own, int(here.sum())]
                        del refined[j]
                        merged = True
                        break
                if merged:
                    break
        return [(now, here, own) for now, here, own, _ in refined]

    def _with_colour(self, colour, now: np.ndarray, here: np.ndarray, seed: np.ndarray, shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A mover's mask in the evidence's frame (``now``) and in frame t (``here``), refined
        with colour from ``seed`` (:func:`refine_with_colour`) where colour separates it."""
        if self.config.colour_refinement and here.any():
            # the residual of flow t-1 -> t marks where the object was in t-1: its own
            # median flow carries the mask into frame t, where colour refines it. Colour
            # starts from all the evidence marks (motion segmentation cuts a flat-coloured
            # object down to its edges, where its flow is); where colour does not separate
            # the object, the motion's segmentation stands
            refined = refine_with_colour(colour(), seed, self._band)
            if refined is not None and shifted(refined, -shift).any():
                return shifted(refined, -shift), refined
        return now, here

    def _declare_refined(self, m: _Motion, now: np.ndarray, here: np.ndarray, shift: np.ndarray, trail: np.ndarray, start: np.ndarray, score: float, kin: int = 0) -> Declaration | None:
        """Declare one mover whose refined mask is ``now`` in the evidence's frame and ``here``
        in frame t, moving by ``shift``, unless it is a misplaced edge or a static point's
        parallax (followed a while, unannounced); follow it (with ``kin``,
        :class:`FollowedObject`'s). The declaration, or None while ``confirm`` holds it."""
        config = self.config
        d = self._scale
        refused = (config.aperture_check and self._misplaced_edge(here, now, shift, m)) or (config.parallax_check and self._static_parallax(now, m))
        obj = FollowedObject.tight(now, 0, 0)
        obj.shift, obj.kin = shift, kin
        self._objects.append(obj)
        obj.paste(self._declared)
        if refused:  # a misplaced edge: followed a while, unannounced
            obj.pending = _Refused(REFUSED_FRAMES)
            return None
        full = cv2.resize(here.astype(np.uint8), self._full_size, interpolation=cv2.INTER_NEAREST).astype(bool)
        change = int(np.median(start[trail]))
        declaration = Declaration(frame=self._frame, change_frame=change, box=extend_to_border(obj.box(d), self._full_size), mask=full, log_likelihood_ratio=score)
        if config.confirm:  # declared ``confirm`` frames later, once its residual has marked it in as many
            obj.pending = _Pending(declaration, obj.box(d))
            return None
        return declaration
