"""What a rendered road is made of, and the regular patterns on it that are not ripples.

:mod:`scenes` renders snow by default; this module gives it the other surfaces a
ripple detector meets on real photos (gravel and dirt roads, asphalt, brick and sett
paving, puddles) and the regular patterns it must not take for washboard: painted
crossings and transverse bars, rumble strips, snow-plough ridges along the road and
the shadows of a picket fence or of trees. Everything is a field over the road
texture (metres on the road plane, ``x`` across, ``y`` along, see :mod:`scenes`), a
pure function of a random generator and the texel coordinates: height [m], albedo
[-], paint coverage [-] or shadow [-].

Why each pattern is here, and how the detector is meant to tell it from ripples
(``docs/DETECTOR.md`` has the measurements):

* **gravel, dirt**: washboard forms on them as on snow (it is best known there), so
  they carry ripples in the training recipe as well as smooth frames; their grain is
  coarser and more contrasted than snow's, and their colour is not white;
* **brick, setts, slabs**: periodic in two directions (joints across *and* along the
  road), so periodicity off the ripple line (``cross_periodicity``) and sharp joints
  (``harmonicity``) veto them;
* **zebra crossings**: bars parallel to the travel direction, periodic across the
  road: the orientation ratio vetoes them, as it does tyre tracks;
* **transverse bars and rumble strips**: rigid, regular bars or grooves *across* the
  road, in the corrugation band: the hardest negatives, ripples in all but their
  shape, and a true hard negative the default model must score low. What tells them
  apart: white paint on asphalt and the shaded wall of a groove are far brighter or
  darker than the road around them, so the detector leaves them out as outliers
  (:mod:`features`, "Preprocessing") and little periodic is left; a group has a few
  bars only (``train_extent``: the share of the window over which the wave
  stands); their edges are sharp (``harmonicity``). Not yet enough: the shipped
  model (trained on them) ranks rumble strips below the core's ripples (ROC AUC
  0.96 calibrated, 0.91 by a model fitted without them) but still flags 90 % of
  the calibrated frames that pass QC (docs/DETECTOR.md);
* **plough ridges**: windrows the blade leaves *along* the road, periodic across it:
  vetoed by the orientation ratio;
* **fence shadows**: a picket fence beside the road throws thin regular shadows
  across it when the sun is low and to the side, in the band: thin lines (strong
  harmonics) whose slant follows the sun;
* **tree shadows, puddles**: irregular dark patches with hard edges, nuisances over
  ripples rather than look-alikes.
"""

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class Material:
    """A road surface material.

    Parameters
    ----------
    albedo : float
        Mean albedo [-].
    relief_octaves : tuple
        (feature size [m], height standard deviation [m]) octaves of its relief at
        roughness 1.
    albedo_octaves : tuple
        (feature size [m], relative standard deviation [-]) octaves of its albedo at
        roughness 1; size 0 is per-texel grain.
    bgr : tuple
        Colour (B, G, R) relative to grey [-]: multiplies the albedo per channel.
    """

    albedo: float
    relief_octaves: tuple
    albedo_octaves: tuple
    bgr: tuple


#: Road materials other than snow. Albedos from the usual tables (fresh asphalt
#: 0.05-0.10, worn 0.12-0.18; dry soil 0.17-0.30; light gravel about 0.3; grass
#: 0.20-0.25). Gravel's stones are 2-6 cm: its grain is strong at 5 cm.
MATERIALS = {
    "gravel": Material(albedo=0.30, relief_octaves=((2.0, 0.012), (0.3, 0.004), (0.05, 0.003)),
                       albedo_octaves=((1.0, 0.08), (0.05, 0.16), (0.0, 0.10)),
                       bgr=(0.80, 0.97, 1.12)),
    "dirt": Material(albedo=0.22, relief_octaves=((2.0, 0.018), (0.5, 0.006), (0.1, 0.002)),
                     albedo_octaves=((1.5, 0.12), (0.3, 0.06), (0.0, 0.04)),
                     bgr=(0.55, 0.90, 1.30)),
    "asphalt": Material(albedo=0.12, relief_octaves=((2.0, 0.003), (0.05, 0.0005)),
                        albedo_octaves=((1.0, 0.06), (0.1, 0.05), (0.0, 0.10)),
                        bgr=(1.05, 1.0, 0.97)),
    "brick": Material(albedo=0.20, relief_octaves=((2.0, 0.003),),
                      albedo_octaves=((1.0, 0.04), (0.0, 0.06)), bgr=(0.55, 0.80, 1.45)),
    "setts": Material(albedo=0.18, relief_octaves=((2.0, 0.004),),
                      albedo_octaves=((1.0, 0.05), (0.0, 0.08)), bgr=(0.95, 1.0, 1.03)),
    "slabs": Material(albedo=0.28, relief_octaves=((2.0, 0.002),),
                      albedo_octaves=((1.0, 0.05), (0.0, 0.05)), bgr=(0.97, 1.0, 1.02)),
}
#: The verge of a road without snow: grass (albedo about 0.2, coarse blades).
VERGE = Material(albedo=0.20, relief_octaves=((1.0, 0.01), (0.1, 0.004)),
                 albedo_octaves=((0.5, 0.15), (0.0, 0.25)), bgr=(0.45, 1.12, 0.80))
#: Materials laid as paving units (:func:`paving_units`).
PAVED = ("brick", "setts", "slabs")
#: Paving units: (length across the road, depth along it) ranges [m], joint width
#: [m], joint depth [m], relative shade spread between units [-]. Bricks 0.2 x 0.1,
#: granite setts about 0.1-0.15 square, concrete slabs 0.3-0.6: their joints repeat
#: in the corrugation band (0.2-1.5 m) or close below it.
PAVING_UNITS_M = {
    "brick": ((0.19, 0.24), (0.09, 0.12), 0.010, 0.004, 0.10),
    "setts": ((0.09, 0.16), (0.09, 0.16), 0.015, 0.008, 0.15),
    "slabs": ((0.3, 0.6), (0.3, 0.6), 0.008, 0.003, 0.06),
}
#: Dome height of a sett's top [m]: setts are rounded by wear.
SETT_DOME_M = 0.006

#: Puddles: albedo of still water seen from above (dark, the sky's reflection
#: averaged in) [-] and the soft edge of a puddle [m]; feature sizes [m] of the
#: noise their shapes are cut from.
PUDDLE_ALBEDO = 0.08
PUDDLE_EDGE_M = 0.05
PUDDLE_OCTAVES = ((2.0, 1.0), (0.5, 0.4))

#: Painted markings (Japanese and European practice): zebra bars 0.45 m wide with
#: 0.45-0.6 m gaps over a crossing 3-4 m long; transverse bars (speed-reduction
#: bars, ladder crossings) 0.3-0.45 m wide every 0.6-1.5 m in groups of 6-15.
ZEBRA_BAR_M = 0.45
ZEBRA_GAP_M = (0.45, 0.6)
ZEBRA_LENGTH_M = (3.0, 4.0)
BAR_WIDTH_M = (0.3, 0.45)
BAR_PERIOD_M = (0.6, 1.5)
BAR_COUNT = (6, 15)
#: Markings start this far [m] beyond the near end of the rendered road.
MARKING_START_M = (0.5, 6.0)

#: Rumble strips: milled grooves 0.18 m long every 0.3 m, 12 mm deep (transverse
#: groups of 10 across the lane, or continuous on the shoulders, 0.4 m wide); raised
#: thermoplastic bars 0.1-0.15 m wide every 0.4-0.6 m, 6 mm high, white.
MILLED_PERIOD_M = (0.28, 0.33)
MILLED_GROOVE_M = 0.18
MILLED_DEPTH_M = 0.012
RAISED_PERIOD_M = (0.4, 0.6)
RAISED_WIDTH_M = (0.10, 0.15)
RAISED_HEIGHT_M = 0.006
RUMBLE_GROUP_COUNT = (8, 14)
RUMBLE_GROUP_GAP_M = (4.0, 12.0)
SHOULDER_STRIP_M = 0.4
SHOULDER_INSET_M = 0.2

#: Plough ridges: windrows along the road of this height [m]; their line wanders
#: sideways by this much [m] over this length [m].
PLOUGH_RIDGE_HEIGHT_M = (0.01, 0.03)
PLOUGH_WANDER_M = 0.05
PLOUGH_WANDER_SCALE_M = 6.0

#: A picket fence: height [m], picket width as a share of the spacing [-], setback
#: beyond the road edge [m].
FENCE_HEIGHT_M = 1.2
FENCE_PICKET_SHARE = (0.3, 0.5)
FENCE_SETBACK_M = 0.8
#: Tree canopy shadow: (feature size [m], std) octaves of the shapes, and the soft
#: edge of a leaf-less winter canopy's shadow [-] of the noise's std.
CANOPY_OCTAVES = ((3.0, 1.0), (0.8, 0.6), (0.25, 0.4))
CANOPY_EDGE = 0.15


def smoothstep(t):
    """Hermite step from 0 (t <= 0) to 1 (t >= 1)."""
    t = np.clip(t, 0, 1)
    return t * t * (3 - 2 * t)


def unit_luminance_bgr(bgr, luminance_bgr):
    """A (B, G, R) colour scaled to unit luminance under the weights ``luminance_bgr``."""
    bgr = np.asarray(bgr, np.float32)
    return (bgr / np.float32(bgr @ np.asarray(luminance_bgr, np.float32))).astype(np.float32)


def material_fields(material, rng, shape, px_per_m, roughness, noise):
    """Relief and albedo of a material over the whole texture.

    Parameters
    ----------
    material : Material
        The material.
    rng : numpy.random.Generator
        Source of the texture.
    shape : tuple of int
        Texture (rows, columns).
    px_per_m : float
        Texture resolution [px/m].
    roughness : float
        Scales the relief and the albedo variation [-], 0 to 1; 0.5 is the
        material's typical look (the octaves are given at 1).
    noise : callable
        ``noise(rng, shape, px_per_m, octaves)``: :func:`scenes.fractal_noise`.

    Returns
    -------
    tuple of numpy.ndarray
        float32 height [m] and albedo [-] of ``shape``.
    """
    scale = np.float32(2.0 * roughness)
    height = scale * noise(rng, shape, px_per_m, material.relief_octaves)
    albedo = np.float32(material.albedo) * (
        1 + scale * noise(rng, shape, px_per_m, material.albedo_octaves))
    return height, np.maximum(albedo, np.float32(0.01))


def paving_units(kind, rng, x_m, y_m):
    """Height and relative shade of brick, sett or slab paving.

    Units are laid in courses across the road (running bond: each course shifted by
    half a unit), with recessed, darker joints; setts are domed.

    Parameters
    ----------
    kind : {"brick", "setts", "slabs"}
        The paving (:data:`PAVING_UNITS_M`).
    rng : numpy.random.Generator
        Source of the unit sizes and shades.
    x_m, y_m : numpy.ndarray
        Texel x (1xC) and y (Rx1) [m].

    Returns
    -------
    tuple of numpy.ndarray
        RxC float32 height [m] (joints negative) and shade factor [-] (1 on average
        over units, darker in the joints).
    """
    across, along, joint, depth, spread = PAVING_UNITS_M[kind]
    length = rng.uniform(*across)
    course = rng.uniform(*along)
    # Courses along y; a random origin, so joints fall anywhere.
    v = y_m / course + rng.uniform(0, 1)
    row = np.floor(v)
    u = x_m / length + 0.5 * (row % 2) + rng.uniform(0, 1)
    column = np.floor(u)
    # Distance to the nearest joint [m], across and along.
    dx = (0.5 - np.abs(u - column - 0.5)) * length
    dy = (0.5 - np.abs(v - row - 0.5)) * course
    to_joint = np.minimum(dx, dy)
    in_joint = smoothstep((joint - to_joint) / (0.5 * joint))
    ids = (row.astype(np.int64) * 7919 + column.astype(np.int64)) % 4096
    shades = (1.0 + spread * rng.standard_normal(4096)).astype(np.float32)
    shade = shades[ids] * (1 - 0.5 * in_joint)
    height = -depth * in_joint
    if kind == "setts":
        # A dome over each sett: 1 at its centre, 0 at its edge.
        height = height + SETT_DOME_M * (1 - np.minimum(1, np.hypot(
            (u - column - 0.5) * 2, (v - row - 0.5) * 2)) ** 2)
    return height.astype(np.float32), shade.astype(np.float32)


def puddle_mask(rng, shape, px_per_m, cover, noise):
    """Where water stands: a soft 0-1 mask covering about ``cover`` of the texture.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the shapes.
    shape : tuple of int
        Texture (rows, columns).
    px_per_m : float
        Texture resolution [px/m].
    cover : float
        Share of the texture under water [-], 0 to 1.
    noise : callable
        :func:`scenes.fractal_noise`.

    Returns
    -------
    numpy.ndarray
        RxC float32 [-].
    """
    # The field's slope is about 1 per feature size: the edge in field units.
    return patches(rng, shape, px_per_m, cover, PUDDLE_OCTAVES,
                   PUDDLE_EDGE_M / PUDDLE_OCTAVES[0][0], noise)


def marking_coverage(kind, rng, x_m, y_m, road_half_width_m, start_m):
    """Paint of a zebra crossing or a group of transverse bars.

    Parameters
    ----------
    kind : {"zebra", "bars"}
        Zebra: bars along the travel direction, side by side across the road;
        bars: transverse bars one after another along the road.
    rng : numpy.random.Generator
        Source of the layout.
    x_m, y_m : numpy.ndarray
        Texel x (1xC) and y (Rx1) [m].
    road_half_width_m : float
        Half the road's width [m]; the paint stops 0.2 m inside the edges.
    start_m : float
        Near end of the rendered road [m].

    Returns
    -------
    numpy.ndarray
        RxC float32 paint coverage [-].
    """
    soft = 0.5 / 64.0
    y0 = start_m + rng.uniform(*MARKING_START_M)
    inside = smoothstep((road_half_width_m - 0.2 - np.abs(x_m)) / soft)
    if kind == "zebra":
        period = ZEBRA_BAR_M + rng.uniform(*ZEBRA_GAP_M)
        length = rng.uniform(*ZEBRA_LENGTH_M)
        phase = np.mod(x_m / period + rng.uniform(0, 1), 1.0) * period
        bars = smoothstep((ZEBRA_BAR_M - phase) / soft) * smoothstep(phase / soft)
        span = smoothstep((y_m - y0) / soft) * smoothstep((y0 + length - y_m) / soft)
        return (bars * span * inside).astype(np.float32)
    if kind != "bars":
        raise ValueError(f"unknown marking {kind!r}")
    period = rng.uniform(*BAR_PERIOD_M)
    width = min(rng.uniform(*BAR_WIDTH_M), 0.7 * period)
    count = int(rng.integers(BAR_COUNT[0], BAR_COUNT[1] + 1))
    offset = y_m - y0
    phase = np.mod(offset, period)
    bars = (smoothstep((width - phase) / soft) * smoothstep(phase / soft)
            * (offset >= 0) * (offset < count * period))
    return (bars * inside).astype(np.float32)


def rumble_strips(kind, rng, x_m, y_m, road_half_width_m, start_m, end_m):
    """Height (and paint) of milled or raised rumble strips.

    Milled grooves come in transverse groups across the whole lane or as continuous
    shoulder strips along both edges (half the time each); raised bars are
    transverse groups of white thermoplastic bars.

    Parameters
    ----------
    kind : {"milled", "raised"}
        The strips.
    rng : numpy.random.Generator
        Source of the layout.
    x_m, y_m : numpy.ndarray
        Texel x (1xC) and y (Rx1) [m].
    road_half_width_m : float
        Half the road's width [m].
    start_m, end_m : float
        The rendered road along y [m].

    Returns
    -------
    tuple of numpy.ndarray
        RxC float32 height [m] and paint coverage [-] (zero for milled strips).
    """
    soft = 1.0 / 64.0
    if kind == "milled":
        period, bar = rng.uniform(*MILLED_PERIOD_M), MILLED_GROOVE_M
        depth = -MILLED_DEPTH_M
    elif kind == "raised":
        period, bar = rng.uniform(*RAISED_PERIOD_M), rng.uniform(*RAISED_WIDTH_M)
        depth = RAISED_HEIGHT_M
    else:
        raise ValueError(f"unknown rumble strips {kind!r}")
    phase = np.mod(y_m - start_m + rng.uniform(0, period), period)
    profile = smoothstep((bar - phase) / soft) * smoothstep(phase / soft)
    if kind == "milled" and rng.random() < 0.5:
        # Shoulder strips: continuous along both edges.
        edge = road_half_width_m - SHOULDER_INSET_M
        across = (smoothstep((np.abs(x_m) - (edge - SHOULDER_STRIP_M)) / soft)
                  * smoothstep((edge - np.abs(x_m)) / soft))
        along = np.ones_like(y_m)
    else:
        across = smoothstep((road_half_width_m - 0.3 - np.abs(x_m)) / soft)
        count = int(rng.integers(RUMBLE_GROUP_COUNT[0], RUMBLE_GROUP_COUNT[1] + 1))
        gap = rng.uniform(*RUMBLE_GROUP_GAP_M)
        group = count * period + gap
        offset = np.mod(y_m - start_m - rng.uniform(0, 3.0), group)
        along = (offset < count * period).astype(np.float32)
    strips = (profile * along * across).astype(np.float32)
    paint = strips if kind == "raised" else np.zeros_like(strips)
    return (depth * strips).astype(np.float32), paint


def plough_ridges(rng, x_m, y_m, spacing_m, noise, px_per_m):
    """Height of the windrows a plough blade leaves along the road [m].

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the ridges' height and wander.
    x_m, y_m : numpy.ndarray
        Texel x (1xC) and y (Rx1) [m].
    spacing_m : float
        Distance between ridges across the road [m].
    noise : callable
        :func:`scenes.fractal_noise`.
    px_per_m : float
        Texture resolution [px/m].

    Returns
    -------
    numpy.ndarray
        RxC float32 height [m]: sharp crests, rounded troughs.
    """
    height = rng.uniform(*PLOUGH_RIDGE_HEIGHT_M)
    wander = PLOUGH_WANDER_M * noise(rng, (y_m.shape[0], 1), px_per_m,
                                     ((PLOUGH_WANDER_SCALE_M, 1.0),))
    phase = (x_m + wander) / spacing_m + rng.uniform(0, 1)
    # 1 - |sin|: a cusp at each crest, like the scallops a blade leaves.
    return (height * (1 - np.abs(np.sin(np.pi * phase)))).astype(np.float32)


def fence_shadow(x_m, y_m, away, per_height, fence_x_m, spacing_m, picket_share, soft_m):
    """Shadow of a picket fence standing along the road at ``x = fence_x_m``.

    A point ``p`` on the road is shaded when the line from it towards the sun meets
    a picket: followed back along the shadow direction ``away`` to the fence line,
    it lands within a picket's width of a picket's centre, no higher than the
    fence's top.

    Parameters
    ----------
    x_m, y_m : numpy.ndarray
        Texel x (1xC) and y (Rx1) [m].
    away : numpy.ndarray
        Horizontal unit vector shadows point along (away from the sun) [-].
    per_height : float
        Shadow length per height of the caster [m/m].
    fence_x_m : float
        The fence's line across the road [m].
    spacing_m : float
        Distance between pickets [m].
    picket_share : float
        Picket width over the spacing [-].
    soft_m : float
        Penumbra width [m].

    Returns
    -------
    numpy.ndarray
        RxC float32 shadow [-], 1 in full shadow; zero when the sun does not shine
        from the fence's side.
    """
    side = math.copysign(1.0, fence_x_m)
    if away[0] * side >= -1e-3:
        return np.zeros((y_m.shape[0], x_m.shape[1]), np.float32)
    # Distance from the fence along the shadow direction, and where that ray left
    # the fence line.
    t = (x_m - fence_x_m) / away[0]
    foot_y = y_m - t * away[1]
    reach = FENCE_HEIGHT_M * per_height
    phase = np.mod(foot_y / spacing_m, 1.0)
    half = 0.5 * picket_share
    to_centre = np.abs(phase - 0.5) * spacing_m
    # The shadow of a picket is as wide across its shadow as the picket itself.
    soft = max(soft_m, 1e-3)
    width = half * spacing_m
    picket = smoothstep((width - to_centre) / soft + 0.5)
    reached = smoothstep((reach - t) / soft) * (t >= 0)
    return (picket * reached).astype(np.float32)


def canopy_shadow(rng, shape, px_per_m, cover, noise):
    """Shadow of bare winter trees over the road: irregular patches, about ``cover``.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the patches.
    shape : tuple of int
        Mask (rows, columns).
    px_per_m : float
        Mask resolution [px/m].
    cover : float
        Share of the road in shadow [-].
    noise : callable
        :func:`scenes.fractal_noise`.

    Returns
    -------
    numpy.ndarray
        float32 shadow [-] of ``shape``.
    """
    return patches(rng, shape, px_per_m, cover, CANOPY_OCTAVES, CANOPY_EDGE, noise)


def patches(rng, shape, px_per_m, cover, octaves, edge, noise):
    """Soft-edged random patches covering about ``cover`` of a field (puddles, shadows).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the shapes.
    shape : tuple of int
        Field (rows, columns).
    px_per_m : float
        Field resolution [px/m].
    cover : float
        Share covered [-], 0 to 1.
    octaves : tuple
        (feature size [m], std) octaves of the noise the patches are cut from.
    edge : float
        Width of the soft edge, in standard deviations of the noise [-].
    noise : callable
        :func:`scenes.fractal_noise`.

    Returns
    -------
    numpy.ndarray
        float32 coverage [-] of ``shape``.
    """
    field = noise(rng, shape, px_per_m, octaves)
    # The level from every 8th texel: the quantile of a smooth field needs no more.
    level = np.quantile(field[::8, ::8], 1 - cover)
    return smoothstep((field - level) / edge + 0.5).astype(np.float32)
