"""Synthetic time-lapse frames of a snowy road with known ground truth.

The renderer draws what a fixed roadside or overhead camera at the Sapporo toll gate
would see: a snow-covered road running away from the camera, snowbanks at its sides,
a treeline and sky beyond, and optionally washboard ripples across the road. It exists
to test the ripple detector and to make sample photos and classifier training sets
whose truth (ripples or not, their wavelength, the road-plane geometry) is exact.

Camera model
------------
Road coordinates are metres on the road plane: ``x`` across the road (0 on the road
centre line, positive to the right looking along the travel direction), ``y`` along
it (0 below the camera), ``z`` up. The camera is a pinhole at
``(camera_offset_m, 0, camera_height_m)`` looking along +y, yawed by
``camera_yaw_deg`` (positive towards +x) and pitched ``camera_pitch_deg`` below the
horizontal; it has square pixels, the principal point at the image centre and a focal
length set by ``horizontal_fov_deg``. There is no lens distortion, so the road plane
maps to the image by one homography ``H = K [r1 r2 t]``. The road surface is rendered
as a texture in road coordinates (:data:`TEXTURE_PX_PER_M`) and warped into the frame
with :func:`cv2.warpPerspective` and that homography, which makes the four truth
points and the top-view rectification exact. The far road is foreshortened to far
less than a texel per pixel, so the texture is warped from a stack of versions
averaged along the road (a mipmap along y, picked per pixel from the warp's Jacobian)
instead of point-sampled: point sampling would alias fine ripples into false long
ones. Above the horizon is sky; objects standing on the road (vehicles, a pole) are
boxes and quads projected with the same camera.

Light
-----
``hour`` is local clock time (UTC+9 by default); the sun's elevation and azimuth come
from the usual declination and hour-angle formulas for the site's latitude and
longitude on ``day_of_year``. Direct sun (beam attenuated by air mass, reddened as the
sun drops), sky light (bluish, fading through twilight) and ``overcast`` (which turns
beam into dim diffuse light) set the brightness, the colour temperature and the
direction and length of cast shadows. A camera with partial auto-exposure and fixed
daylight white balance turns this into pixels, so frames darken and turn blue from
noon to dusk, as in the field study's 11:59-18:08 sequence. The default
``day_of_year`` puts 18:08 in civil twilight; it is chosen for the light, not as the
date of the field sequence.

Ripples
-------
Washboard crests run across the road (perpendicular to the travel direction) over the
stretch ``ripple_stretch_m``. They are a height profile (a sine with a little second
harmonic, since real crests are asymmetric, and a slow phase wander) whose slopes are
shaded by the sun: a low sun along the road shows them strongly, a sun across the road
or an overcast sky hardly at all. Snow also gathers dirt in the troughs, so a weak
albedo pattern keeps them faintly visible in diffuse light. ``ripple_contrast``
scales both.

Distractors
-----------
Each is something a ripple detector must not mistake for ripples, or must see through:

* snow relief and grain (``snow_roughness``): broadband texture in both directions;
* tire tracks: dark stripes along the road, which vary across it but not along it;
* lane markings: a dashed centre line is periodic along the road, at 10 m, far from
  any ripple wavelength;
* snowbank edges and the banks' shadows on the road when the sun is low: long edges
  along the road;
* a lamp pole and its shadow, a single dark band that crosses the road at an angle
  set by the hour;
* passing vehicles: dark boxes on wheels that occlude part of the road and cast
  shadows;
* falling snow: bright flakes in front of everything, larger and streaked near the
  camera, and the haze it adds with distance;
* sensor noise, amplified as the exposure gain rises at dusk, and a real JPEG
  encode-decode at ``jpeg_quality``.

Everything is deterministic: the snow surface, banks, tracks and treeline come from
``snow_texture_seed`` (so a fixed camera sees the same road all day), vehicles,
flakes and noise from ``seed``. Rendering is vectorised numpy and OpenCV.

Speed
-----
A time-lapse camera renders many frames of one fixed scene, so what does not change
between its frames is computed once and cached (a few cameras at a time, as
read-only arrays): the camera's view of the fixed scene (:func:`camera_view`: pixel
rays, sky, treeline, distances, the mipmap plan) and its snow surface
(:func:`snow_surface`: relief, albedo, tracks, paint). The per-texel and per-pixel
arithmetic of a frame runs in a few compiled kernels (numba, float32, no fast-math)
that evaluate the NumPy formulas in the same order, so a frame is byte-identical to
the uncached NumPy rendering, whatever was rendered before it.
"""

import dataclasses
import functools
import math
import statistics

import cv2
import numba
import numpy as np

from corrugation.pipeline.vision import road_surfaces

# --- Geometry --------------------------------------------------------------------
#: Resolution of the road texture [px/m]: a 0.1 m ripple still spans 6 texels.
TEXTURE_PX_PER_M = 64.0
#: Resolution of the shadow masks [px/m]; shadows are soft, so a quarter of the
#: texture's resolution is enough and keeps their blurs cheap.
MASK_PX_PER_M = 16.0
#: Noise grid cells per feature size of a fractal_noise octave [-].
NOISE_SUBCELLS = 4
#: Number of mipmap levels along the road (each halves the resolution along y); six
#: reach 32 texels per pixel, the foreshortening at about 40 m with the defaults.
MIP_LEVELS = 6
#: Extra road length rendered in front of the nearest visible ground [m], so that the
#: texture covers the bottom of the frame.
NEAR_MARGIN_M = 0.5
#: Rays closer to horizontal than this count as not reaching the ground [-].
HORIZON_EPSILON = 1e-6
#: Objects (vehicles, pole) with a corner nearer the camera plane than this are not
#: drawn [m]: their projection would be unbounded.
NEAR_CLIP_M = 0.3
#: Fractional bits of polygon vertices given to cv2's fill functions [-].
DRAW_SHIFT_BITS = 4
#: Smallest ripple wavelength rendered [m]: 6.4 texels a period.
MIN_RIPPLE_WAVELENGTH_M = 0.1

# --- Snow surface -------------------------------------------------------------------
#: Width of snowbank rendered beyond each road edge [m].
BANK_WIDTH_M = 3.0
#: Height of the snowbanks [m] and the width over which they rise from the road [m].
BANK_HEIGHT_M = 0.8
BANK_RISE_M = 1.2
#: How far the road edges wander sideways [m] and over what length [m].
ROAD_EDGE_WANDER_M = 0.2
ROAD_EDGE_WANDER_SCALE_M = 3.0
#: Albedo of traffic-greyed compacted snow on the road and of fresh bank snow [-],
#: and the width over which one turns into the other at the road edge [m].
ROAD_SNOW_ALBEDO = 0.70
BANK_SNOW_ALBEDO = 0.90
BANK_ALBEDO_BLEND_M = 0.3
#: Snow relief at roughness 1: (feature size [m], height standard deviation [m]).
SNOW_RELIEF_OCTAVES = ((2.0, 0.020), (0.6, 0.008), (0.2, 0.003))
#: Albedo variation at roughness 1: (feature size [m], relative std [-]); size 0 is
#: per-texel grain.
SNOW_ALBEDO_OCTAVES = ((1.0, 0.05), (0.25, 0.03), (0.0, 0.03))
#: Blend width at the outer texture border [m]: the border is replicated into the
#: distance, so it is made uniform first to avoid streaks.
BORDER_BLEND_M = 1.0

# --- Tire tracks and markings ---------------------------------------------------------
#: Track gauge of a car: distance between the wheel paths of one lane [m].
WHEEL_GAUGE_M = 1.5
#: Soft edge of a tire track [m].
TRACK_EDGE_M = 0.1
#: Sideways meander of a wheel path [m] and its length scale [m].
TRACK_MEANDER_M = 0.06
TRACK_MEANDER_SCALE_M = 10.0
#: Paint line width [m]; the centre line's dash and gap [m] (a 10 m period); edge
#: lines' distance inside the road edge [m].
MARKING_WIDTH_M = 0.15
CENTRE_DASH_M = 5.0
CENTRE_GAP_M = 5.0
EDGE_LINE_INSET_M = 0.3
#: Albedo of exposed paint (B, G, R) [-], fraction of it still under snow [-], and
#: the patchiness of that snow: (feature size [m], std) octaves.
PAINT_ALBEDO_BGR = (0.86, 0.88, 0.88)
PAINT_SNOW_COVER = 0.45
PAINT_WEAR_OCTAVES = ((0.8, 1.0), (0.2, 0.5))

# --- Ripples -----------------------------------------------------------------------
#: Largest crest slope, at ripple_contrast 1 [m/m]: 11 degrees.
RIPPLE_MAX_SLOPE = 0.2
#: Relative amplitude of the second harmonic, which makes crests asymmetric [-].
RIPPLE_SKEW = 0.2
#: Slow wander of the crest phase [rad] and its length scale [m].
RIPPLE_PHASE_WANDER_RAD = 0.3
RIPPLE_PHASE_WANDER_SCALE_M = 8.0
#: Darkening of the troughs (dirt) at ripple_contrast 1 [-].
RIPPLE_TROUGH_DARKENING = 0.10
#: Taper at the ends of the rippled stretch and inside the road edges [m].
RIPPLE_TAPER_M = 1.0
RIPPLE_EDGE_TAPER_M = 0.4
#: Crest height varies across the road by this fraction [-] over this scale [m].
RIPPLE_ACROSS_VARIATION = 0.25
RIPPLE_ACROSS_SCALE_M = 2.0
#: Irregular washboard at ripple_irregularity 1: extra phase wander along the road
#: [rad] over a length scale [m] (the crest spacing varies by about a fifth), crests
#: bent across the road by up to this phase [rad] over this scale [m], and broken:
#: the crest height falls by up to this share [-] in patches of this size [m].
IRREGULAR_WANDER_RAD = 1.5
IRREGULAR_WANDER_SCALE_M = 2.5
CREST_BEND_RAD = 1.5
CREST_BEND_SCALE_M = 2.0
CREST_BREAK_DEPTH = 0.8
CREST_BREAK_SCALE_M = 1.5

# --- Light ----------------------------------------------------------------------------
#: The toll gate (``data/sites/sapporo-tollgate.toml``) and Japan Standard Time.
SAPPORO_LATITUDE_DEG = 43.076
SAPPORO_LONGITUDE_DEG = 141.341
JST_UTC_OFFSET_H = 9.0
#: Default day: 21 March, when the field sequence's 18:08 falls in civil twilight.
DEFAULT_DAY_OF_YEAR = 80
#: Meinel's clear-sky beam model: transmittance per air mass and its exponent [-].
BEAM_TRANSMITTANCE = 0.7
BEAM_AIR_MASS_EXPONENT = 0.678
#: Clear-sky diffuse light on a horizontal surface, in units of the extraterrestrial
#: beam: its value at sunset [-], its growth with sin(elevation) [-] and exponent [-].
SKY_AT_SUNSET = 0.004
SKY_DIFFUSE_GAIN = 0.14
SKY_DIFFUSE_EXPONENT = 0.8
#: Twilight: sky light falls e-fold per this much solar depression [deg] (about 100x
#: from sunset to civil dusk at -6 degrees).
TWILIGHT_DECAY_DEG = 1.3
#: Share of clear-sky global light that a full overcast lets through, all diffuse [-].
OVERCAST_TRANSMISSION = 0.35
#: Colour temperature of the sun against its elevation: (elevation [deg], [K]).
SUN_CCT_BY_ELEVATION = ((0.0, 1900.0), (5.0, 2700.0), (10.0, 3400.0), (20.0, 4300.0),
                        (40.0, 5200.0), (90.0, 5600.0))
#: Colour temperature of clear sky light against solar elevation: deep blue twilight,
#: warmer at sunset, blue by day.
SKY_CCT_BY_ELEVATION = ((-6.0, 16000.0), (0.0, 9000.0), (10.0, 11000.0),
                        (90.0, 12000.0))
#: Colour temperature of an overcast sky [K] and of the camera's fixed white
#: balance [K].
OVERCAST_CCT_K = 6800.0
WHITE_BALANCE_K = 5500.0
#: Sky radiance at the zenith and at the horizon, relative to the horizontal sky
#: light, for a clear sky [-]; an overcast sky is uniform at OVERCAST_SKY_RADIANCE.
CLEAR_SKY_ZENITH = 0.7
CLEAR_SKY_HORIZON = 1.4
OVERCAST_SKY_RADIANCE = 1.15
#: Share of the sun's colour in the horizon's [-].
HORIZON_SUN_TINT = 0.5
#: Exponent applied to the sky-light colour to get the colour of the clear sky
#: itself [-]: 2.5 makes a 12000 K sky about three times bluer than red, as in photos.
CLEAR_SKY_SATURATION = 2.5
#: Rec. 709 luminance weights of (B, G, R) [-].
LUMINANCE_BGR = np.array([0.0722, 0.7152, 0.2126])
#: Glow around the sun: strength relative to the beam [-] and width in (1 - cos) [-].
SUN_GLOW_STRENGTH = 0.25
SUN_GLOW_WIDTH = 0.02
#: Clear-sky global light at this solar elevation is the exposure reference [deg].
REFERENCE_ELEVATION_DEG = 45.0
#: Linear output of a white surface under the reference light [-].
EXPOSURE_WHITE = 0.85
#: Auto-exposure makes up this power of a light loss [-], up to a gain of [-].
AUTO_EXPOSURE_EXPONENT = 0.7
MAX_EXPOSURE_GAIN = 64.0
#: Display gamma of the camera's tone curve [-].
DISPLAY_GAMMA = 2.2
#: Standard normal quantiles at the centres of 256 equal-probability bins: sensor
#: noise is drawn as random bytes looked up in this table.
GAUSSIAN_QUANTILES = np.array([statistics.NormalDist().inv_cdf((i + 0.5) / 256)
                               for i in range(256)], np.float32)

# --- Haze, background ----------------------------------------------------------------
#: Haze extinction in clear air [1/m] and added per flake per megapixel [1/m].
CLEAR_AIR_EXTINCTION_PER_M = 1.0 / 400.0
SNOW_EXTINCTION_PER_FLAKE_DENSITY = 5.5e-6
#: Treeline: distance beyond the rendered road [m], height range [m], albedo [-], and
#: half-width of the gap the road cuts through it beyond the road edges [m].
TREELINE_BEYOND_ROAD_M = 60.0
TREE_HEIGHT_M = (6.0, 14.0)
TREE_ALBEDO = 0.10
TREE_SNOW_ALBEDO = 0.65
TREE_GAP_M = 2.0
#: Treeline sampling [px/m]; length scale of the skyline's rise and fall [m]; mean
#: spacing of the conifers [m] and its relative variation [-]; how far down their
#: crowns taper between spires [-]; snow on the branches: (feature size [m], std)
#: octaves and the noise level above which a patch is snowy [-]; the treeline's
#: half-width as a multiple of its distance (covers a 150 degree view) [-].
TREELINE_PX_PER_M = 8.0
SKYLINE_SCALE_M = 12.0
TREE_SPACING_M = 3.0
TREE_SPACING_VARIATION = 0.3
TREE_TAPER = 0.35
TREE_SNOW_OCTAVES = ((1.0, 1.0), (0.3, 0.5))
TREE_SNOW_THRESHOLD = 0.6
TREELINE_SPAN_FACTOR = 4.0
#: Lens blur (standard deviation) [px].
LENS_BLUR_PX = 0.7

# --- Objects --------------------------------------------------------------------------
#: The lamp pole: height [m], diameter [m], setback beyond the right road edge [m],
#: albedo [-]; its shadow is cut at a length [m].
POLE_HEIGHT_M = 8.0
POLE_DIAMETER_M = 0.25
POLE_SETBACK_M = 1.0
POLE_ALBEDO = 0.30
MAX_SHADOW_LENGTH_M = 300.0
#: Mean share of the beam on a round object (pole, flake): its lit half faces the
#: sun [-]; also the share of sky seen by a vertical face.
HALF_LIT = 0.5
#: Penumbra blur of cast shadows [m].
PENUMBRA_M = 0.06
#: Vehicle shapes: (length, width, height, ground clearance) [m]: car, van, truck.
VEHICLE_SHAPES_M = ((4.5, 1.7, 1.45, 0.25), (4.8, 1.8, 1.95, 0.25),
                    (7.0, 2.2, 2.8, 0.40))
#: Dark body albedos (B, G, R) [-]: black, grey, navy, dark red, dark green.
VEHICLE_ALBEDOS_BGR = ((0.04, 0.04, 0.04), (0.10, 0.10, 0.10), (0.18, 0.06, 0.04),
                       (0.04, 0.04, 0.16), (0.06, 0.10, 0.05))
#: Wheel radius [m], distance of the axles from the body ends [m], tyre albedo [-],
#: number of sides of a drawn wheel.
WHEEL_RADIUS_M = 0.33
AXLE_INSET_M = 0.8
TYRE_ALBEDO = 0.03
WHEEL_SIDES = 16
#: Vehicles stand at least this far beyond the nearest visible ground [m] and within
#: this fraction of the rendered road [-], one per slot of this length [m].
VEHICLE_NEAR_M = 3.0
VEHICLE_FAR_FRACTION = 0.85
VEHICLE_SLOT_M = 9.0
#: Standard deviation of a vehicle's offset from its lane centre [m].
VEHICLE_LANE_JITTER_M = 0.1
#: Sky light under a vehicle is cut by this fraction [-], over this margin [m].
VEHICLE_OCCLUSION = 0.7
VEHICLE_OCCLUSION_MARGIN_M = 0.3

# --- Falling snow ---------------------------------------------------------------------
#: Flake classes: (share of flakes, blur std [px], streak length [px], alpha [-]):
#: far specks, mid flakes, and large out-of-focus flakes near the lens.
FLAKE_CLASSES = ((0.6, 0.6, 2.0, 0.55), (0.3, 1.0, 6.0, 0.5), (0.1, 2.5, 18.0, 0.35))
#: Streaks lean this far sideways per unit fall (wind) [-].
FLAKE_WIND_SLANT = 0.15

# --- Random streams -------------------------------------------------------------------
# Independent generators, so that turning one feature on leaves the others unchanged.
STREAM_TEXTURE, STREAM_VEHICLES, STREAM_FLAKES, STREAM_NOISE, STREAM_DAY = range(5)

# --- Caches of a fixed camera ----------------------------------------------------------
#: Cameras (and snow surfaces) whose fixed parts are kept [-]: a site has a few
#: cameras; each entry holds some tens of MB of arrays.
CACHE_SIZE = 4
#: SceneSpec fields that fix what a camera sees of the fixed scene: the pixel rays,
#: the rendered stretch, the treeline and the mipmap plan (:func:`camera_view`).
VIEW_FIELDS = ("image_width_px", "image_height_px", "camera_height_m",
               "camera_pitch_deg", "camera_yaw_deg", "horizontal_fov_deg",
               "camera_offset_m", "visible_road_length_m", "road_width_m",
               "snow_texture_seed")
#: SceneSpec fields that, with the rendered stretch, fix the snow surface: relief,
#: albedo, tire tracks and markings (:func:`snow_surface`).
SURFACE_FIELDS = ("road_width_m", "snow_texture_seed", "snow_roughness",
                  "tire_track_count", "tire_track_width_m", "tire_track_darkness",
                  "lane_markings", "surface_material", "puddle_cover", "road_marking",
                  "rumble_strips", "plough_ridge_spacing_m")

# --- A day ---------------------------------------------------------------------------
#: Mean number of vehicles in a frame of :func:`render_day` [-].
DAY_VEHICLES_PER_FRAME = 0.6


@dataclasses.dataclass(frozen=True)
class SceneSpec:
    """Everything that defines one synthetic frame.

    Parameters
    ----------
    image_width_px, image_height_px : int
        Frame size [px].
    camera_height_m : float
        Height of the camera's centre above the road surface [m].
    camera_pitch_deg : float
        Tilt of the optical axis below the horizontal [deg], in (0, 90]; 90 looks
        straight down.
    camera_yaw_deg : float
        Turn of the optical axis from the road axis towards +x [deg].
    horizontal_fov_deg : float
        Horizontal field of view [deg].
    camera_offset_m : float
        Lateral offset of the camera from the road centre line, along +x [m].
    road_width_m : float
        Width of the road between the snowbanks [m].
    visible_road_length_m : float
        Length of road rendered in detail from the nearest ground in view [m];
        beyond it the road continues as a smooth far field.
    road_bearing_deg : float
        Compass bearing of the travel direction +y [deg] (0 north, 90 east); with
        ``hour`` it sets where the sun stands relative to the road. The default
        road runs east, so the afternoon sun sinks behind the camera and shines
        more and more along the road, the light that shows crests best.
    snow_texture_seed : int
        Seed of the snow surface, banks, tire-track meander, markings' wear and
        treeline: the fixed scene.
    snow_roughness : float
        Amplitude of snow relief and grain [-], 0 (smooth) to 1 (rough).
    tire_track_count : int
        Number of wheel paths along the road [-]; pairs at the car gauge, one pair
        per lane, lanes evenly spread across the road.
    tire_track_width_m : float
        Width of a wheel path [m].
    tire_track_darkness : float
        Fraction of albedo lost in a wheel path [-], 0 to 1.
    lane_markings : bool
        Draw a dashed centre line and solid edge lines, partly under snow.
    ripple_wavelength_m : float or None
        Distance between ripple crests along the road [m]; 0 or None: no ripples.
    ripple_contrast : float
        Ripple visibility [-], 0 to 1: scales crest slope and trough darkening; what
        shows in the frame depends on the light as well.
    ripple_phase_rad : float
        Phase of the crest profile at y = 0 [rad].
    ripple_irregularity : float
        How far the washboard departs from a regular train [-], 0 to 1: the crest
        spacing wanders, crests bend across the road and break into patches
        (:data:`IRREGULAR_WANDER_RAD`, :data:`CREST_BEND_RAD`,
        :data:`CREST_BREAK_DEPTH`); 0 is the regular train.
    ripple_stretch_m : tuple of float or None
        (start, end) along the road of the rippled stretch [m]; None: all the road.
    hour : float
        Local clock time [h], e.g. 11.98 to 18.13.
    day_of_year : int
        Day of the year (1 = 1 January) [-].
    latitude_deg, longitude_deg : float
        Site latitude and longitude [deg]; the toll gate by default.
    utc_offset_h : float
        Offset of local time from UTC [h].
    overcast : float
        Cloud cover [-], 0 (clear) to 1 (overcast: no direct sun, no shadows).
    pole_distance_m : float or None
        Distance along the road of a lamp pole standing beyond the right road edge
        [m]; None: no pole.
    vehicle_count : int
        Number of vehicles on the road [-].
    surface_material : str
        What the road is made of: ``"snow"`` (the default) or one of
        :data:`road_surfaces.MATERIALS` (gravel, dirt, asphalt, brick, setts,
        slabs); roads without snow have grass verges instead of snowbanks.
        ``snow_roughness`` scales their relief and grain too.
    puddle_cover : float
        Share of the road under standing water or slush [-], 0 to 1.
    road_marking : str or None
        ``"zebra"`` (a crossing's bars along the road) or ``"bars"`` (a group of
        transverse bars), painted near the camera; None: none.
    rumble_strips : str or None
        ``"milled"`` (grooves, in transverse groups or on the shoulders) or
        ``"raised"`` (white bars in transverse groups); None: none.
    plough_ridge_spacing_m : float or None
        Spacing across the road of the ridges a plough leaves along it [m]; None:
        none.
    fence_post_spacing_m : float or None
        Spacing of the pickets of a fence along the right road edge [m]; its
        shadows cross the road when the sun is low on that side. None: no fence.
    tree_shadow_cover : float
        Share of the road in the shadow of bare trees when the sun shines [-].
    snowfall_flakes_per_mpx : float
        Falling snow: flakes per megapixel of frame [1/Mpx]; 0 none, about 500
        light, 3000 heavy.
    sensor_noise_dn : float
        Standard deviation of sensor noise at unit exposure gain [DN].
    jpeg_quality : int or None
        Quality of the JPEG encode-decode the frame goes through, 1 to 100; None:
        no compression.
    seed : int
        Seed of the frame's vehicles, flakes and noise.
    """

    image_width_px: int = 1280
    image_height_px: int = 960
    camera_height_m: float = 4.0
    camera_pitch_deg: float = 16.0
    camera_yaw_deg: float = 0.0
    horizontal_fov_deg: float = 60.0
    camera_offset_m: float = 0.0
    road_width_m: float = 7.0
    visible_road_length_m: float = 40.0
    road_bearing_deg: float = 90.0
    snow_texture_seed: int = 0
    snow_roughness: float = 0.5
    tire_track_count: int = 4
    tire_track_width_m: float = 0.5
    tire_track_darkness: float = 0.25
    lane_markings: bool = False
    ripple_wavelength_m: float | None = None
    ripple_contrast: float = 0.6
    ripple_phase_rad: float = 0.0
    ripple_irregularity: float = 0.0
    ripple_stretch_m: tuple[float, float] | None = None
    hour: float = 14.0
    day_of_year: int = DEFAULT_DAY_OF_YEAR
    latitude_deg: float = SAPPORO_LATITUDE_DEG
    longitude_deg: float = SAPPORO_LONGITUDE_DEG
    utc_offset_h: float = JST_UTC_OFFSET_H
    overcast: float = 0.2
    pole_distance_m: float | None = 12.0
    vehicle_count: int = 0
    surface_material: str = "snow"
    puddle_cover: float = 0.0
    road_marking: str | None = None
    rumble_strips: str | None = None
    plough_ridge_spacing_m: float | None = None
    fence_post_spacing_m: float | None = None
    tree_shadow_cover: float = 0.0
    snowfall_flakes_per_mpx: float = 0.0
    sensor_noise_dn: float = 2.0
    jpeg_quality: int | None = 90
    seed: int = 0

    def __post_init__(self):
        checks = [
            (self.image_width_px > 0 and self.image_height_px > 0, "image size"),
            (self.camera_height_m > 0, "camera_height_m"),
            (0 < self.camera_pitch_deg <= 90, "camera_pitch_deg"),
            (0 < self.horizontal_fov_deg < 180, "horizontal_fov_deg"),
            (self.road_width_m > 0, "road_width_m"),
            (self.visible_road_length_m > 0, "visible_road_length_m"),
            (0 <= self.snow_roughness <= 1, "snow_roughness"),
            (self.tire_track_count >= 0, "tire_track_count"),
            (self.tire_track_width_m > 0, "tire_track_width_m"),
            (0 <= self.tire_track_darkness <= 1, "tire_track_darkness"),
            (not self.ripple_wavelength_m
             or self.ripple_wavelength_m >= MIN_RIPPLE_WAVELENGTH_M,
             f"ripple_wavelength_m (0, None or >= {MIN_RIPPLE_WAVELENGTH_M} m)"),
            (0 <= self.ripple_contrast <= 1, "ripple_contrast"),
            (0 <= self.ripple_irregularity <= 1, "ripple_irregularity"),
            (self.ripple_stretch_m is None
             or self.ripple_stretch_m[0] < self.ripple_stretch_m[1],
             "ripple_stretch_m"),
            (1 <= self.day_of_year <= 366, "day_of_year"),
            (0 <= self.overcast <= 1, "overcast"),
            (self.vehicle_count >= 0, "vehicle_count"),
            (self.surface_material == "snow"
             or self.surface_material in road_surfaces.MATERIALS, "surface_material"),
            (0 <= self.puddle_cover < 1, "puddle_cover"),
            (self.road_marking in (None, "zebra", "bars"), "road_marking"),
            (self.rumble_strips in (None, "milled", "raised"), "rumble_strips"),
            (self.plough_ridge_spacing_m is None or self.plough_ridge_spacing_m > 0,
             "plough_ridge_spacing_m"),
            (self.fence_post_spacing_m is None or self.fence_post_spacing_m > 0,
             "fence_post_spacing_m"),
            (0 <= self.tree_shadow_cover < 1, "tree_shadow_cover"),
            (self.snowfall_flakes_per_mpx >= 0, "snowfall_flakes_per_mpx"),
            (self.sensor_noise_dn >= 0, "sensor_noise_dn"),
            (self.jpeg_quality is None or 1 <= self.jpeg_quality <= 100,
             "jpeg_quality"),
        ]
        for ok, name in checks:
            if not ok:
                raise ValueError(f"SceneSpec: invalid {name}")


@dataclasses.dataclass(frozen=True, eq=False)
class SceneTruth:
    """What a frame shows, exactly.

    Parameters
    ----------
    ripple_present : bool
        Whether ripples are rendered on the visible road.
    ripple_wavelength_m : float or None
        Their crest spacing [m]; None without ripples.
    ripple_stretch_m : tuple of float or None
        (start, end) along the road of the rippled part of the rendered road [m].
    image_points : numpy.ndarray
        4x2 pixel coordinates [px] of ``road_points_m``; they may lie outside the
        frame for unusual cameras, the homography is exact either way.
    road_points_m : numpy.ndarray
        4x2 road-plane points [m], (x across, y along): the road edges at a quarter
        and three quarters of the rendered road (of its part in the frame, for a
        camera that sees no horizon), in the order near left, near right, far
        right, far left.
    road_to_image : numpy.ndarray
        3x3 homography from road coordinates [m] to pixels [px].
    road_polygon : numpy.ndarray
        Nx2 outline [px] of the rendered road (between the edges, over the rendered
        length), clipped to the frame.
    travel_direction : numpy.ndarray
        Unit vector of travel in road coordinates [-]: (0, 1).
    sun_elevation_deg, sun_azimuth_deg : float
        Sun position [deg]; azimuth is a compass bearing.
    spec : SceneSpec
        The spec rendered.
    """

    ripple_present: bool
    ripple_wavelength_m: float | None
    ripple_stretch_m: tuple[float, float] | None
    image_points: np.ndarray
    road_points_m: np.ndarray
    road_to_image: np.ndarray
    road_polygon: np.ndarray
    travel_direction: np.ndarray
    sun_elevation_deg: float
    sun_azimuth_deg: float
    spec: SceneSpec


@dataclasses.dataclass(frozen=True, eq=False)
class _Light:
    """Light of one frame, exposure and white balance applied (linear BGR)."""

    elevation_deg: float
    azimuth_deg: float
    sun_direction: np.ndarray   # unit vector towards the sun, road coordinates
    sun_bgr: np.ndarray         # beam on a surface facing the sun
    sky_bgr: np.ndarray         # sky light on a horizontal surface
    zenith_bgr: np.ndarray      # sky radiance at the zenith
    horizon_bgr: np.ndarray     # sky radiance at the horizon, also the haze colour
    gain: float                 # auto-exposure gain over the reference light [-]


@dataclasses.dataclass(frozen=True)
class _Vehicle:
    """A box on wheels standing on the road."""

    x_m: float
    y_m: float
    length_m: float
    width_m: float
    height_m: float
    clearance_m: float
    albedo_bgr: tuple


@dataclasses.dataclass(frozen=True, eq=False)
class _Surface:
    """The fixed snow surface of a camera's rendered stretch (read-only arrays)."""

    shape: tuple                # texture (rows, columns)
    to_texel: np.ndarray        # 3x3 map from road metres to texels
    x_m: np.ndarray             # texel x (1xC) [m]
    y_m: np.ndarray             # texel y (Rx1) [m]
    edges_m: tuple              # left and right road-edge x per row (Rx1) [m]
    height_m: np.ndarray        # relief without ripples (RxC) [m]
    albedo: np.ndarray          # albedo without ripples or paint (RxC) [-]
    paint: np.ndarray | None    # paint coverage of the markings (RxC) [-], or None
    road_share: np.ndarray | None  # 1 on the road, 0 on the verge (RxC) [-]: the
                                # colours' blend; None on snow (no tint)
    road_bgr: np.ndarray        # colour of the road material (3,) [-]
    verge_bgr: np.ndarray       # colour of the verge (3,) [-]


@dataclasses.dataclass(frozen=True, eq=False)
class _MipLevel:
    """One mipmap level's share of the frame for a fixed camera."""

    level: int                  # halvings of the texture along y [-]
    window: tuple               # (rows, columns) slices of the frame it covers
    size: tuple                 # (width, height) of the window [px]
    texel_to_window: np.ndarray  # 3x3 homography, level texel to window pixel
    weight: np.ndarray          # HxWx1 float32 weight of the level in the window [-]


@dataclasses.dataclass(frozen=True, eq=False)
class _SkyRays:
    """Rays through the sky pixels of a fixed camera (1-D float32, read-only)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    norm: np.ndarray            # ray lengths [-]
    zenith_share: np.ndarray    # Nx1 weight of the zenith colour [-]
    horizon_share: np.ndarray   # Nx1 weight of the horizon colour [-]


@dataclasses.dataclass(frozen=True, eq=False)
class _View:
    """What a fixed camera sees of the fixed scene (read-only arrays)."""

    stretch: tuple              # rendered road (start, end) [m]
    distance_m: np.ndarray      # HxW distance to the ground or trees (0: sky) [m]
    sky_index: np.ndarray       # flat indices of the sky pixels
    sky_rays: _SkyRays          # their rays
    tree_index: np.ndarray      # flat indices of the tree pixels
    tree_albedo: np.ndarray     # Nx1 albedo of each tree pixel [-]
    mip_plan: tuple             # of _MipLevel, see mip_plan


@dataclasses.dataclass(frozen=True, eq=False)
class _Ripples:
    """A frame's ripples as row and column factors (see :func:`ripple_factors`)."""

    along: np.ndarray           # taper along the road (R) [-]; empty: no ripples
    across: np.ndarray          # taper and crest-height variation across it (C) [-]
    profile: np.ndarray         # crest profile (R) [-]
    amplitude_m: np.float32     # height of the fundamental [m]
    darkening: np.float32       # trough darkening at full envelope [-]
    trough_rows: np.ndarray     # 1 - profile / (1 + skew) (R) [-]


#: Empty arrays: the lighting kernel's "none" for optional fields and rows.
_NO_FIELD = np.zeros((0, 0), np.float32)
_NO_ROW = np.zeros(0, np.float32)
_NO_RIPPLES = _Ripples(along=_NO_ROW, across=_NO_ROW, profile=_NO_ROW,
                       amplitude_m=np.float32(0), darkening=np.float32(0),
                       trough_rows=_NO_ROW)
#: The paint's albedo as the kernel takes it.
_PAINT_ALBEDO_BGR = np.array(PAINT_ALBEDO_BGR, np.float32)
#: No sensor noise, for the quantising kernel.
_NO_BYTES = np.zeros(0, np.uint8)


#: Compiled kernels: cached on disk, no GIL, NumPy's division semantics. They use
#: float32 arithmetic only (no fast-math), so they give NumPy's bits exactly.
_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


def _only(spec, fields):
    """The spec with every field but ``fields`` at its default: a cache key."""
    return SceneSpec(**{name: getattr(spec, name) for name in fields})


def _frozen(array):
    """``array`` itself, made read-only (it is shared through a cache)."""
    array.setflags(write=False)
    return array


# === Light =====================================================================

def solar_position(hour, day_of_year, latitude_deg=SAPPORO_LATITUDE_DEG,
                   longitude_deg=SAPPORO_LONGITUDE_DEG, utc_offset_h=JST_UTC_OFFSET_H):
    """Sun elevation and azimuth from the declination and hour angle.

    Cooper's declination and the usual equation-of-time fit; good to about a degree,
    plenty for shading.

    Parameters
    ----------
    hour : float
        Local clock time [h].
    day_of_year : int
        Day of the year [-], 1 = 1 January.
    latitude_deg, longitude_deg : float
        Site position [deg], east positive.
    utc_offset_h : float
        Offset of the local clock from UTC [h].

    Returns
    -------
    tuple of float
        Elevation above the horizon [deg] and azimuth as a compass bearing [deg].
    """
    declination = math.radians(23.44) * math.sin(2 * math.pi * (284 + day_of_year)
                                                 / 365)
    b = 2 * math.pi * (day_of_year - 81) / 364
    equation_of_time_min = (9.87 * math.sin(2 * b) - 7.53 * math.cos(b)
                            - 1.5 * math.sin(b))
    solar_hour = hour + (4 * (longitude_deg - 15 * utc_offset_h)
                         + equation_of_time_min) / 60
    hour_angle = math.radians(15 * (solar_hour - 12))
    latitude = math.radians(latitude_deg)
    sin_elevation = (math.sin(latitude) * math.sin(declination)
                     + math.cos(latitude) * math.cos(declination)
                     * math.cos(hour_angle))
    azimuth = math.atan2(math.sin(hour_angle), math.cos(hour_angle) * math.sin(latitude)
                         - math.tan(declination) * math.cos(latitude)) + math.pi
    return math.degrees(math.asin(sin_elevation)), math.degrees(azimuth) % 360


def kelvin_to_bgr(temperature_k):
    """Colour of a black body, scaled to unit luminance.

    Tanner Helland's fit to the CIE black-body colours, good from 1000 to 40000 K.

    Parameters
    ----------
    temperature_k : float
        Colour temperature [K].

    Returns
    -------
    numpy.ndarray
        (B, G, R) with Rec. 709 luminance 1 [-].
    """
    t = temperature_k / 100
    if t <= 66:
        red = 255.0
        green = 99.4708025861 * math.log(t) - 161.1195681661
        blue = 0.0 if t <= 19 else 138.5177312231 * math.log(t - 10) - 305.0447927307
    else:
        red = 329.698727446 * (t - 60) ** -0.1332047592
        green = 288.1221695283 * (t - 60) ** -0.0755148492
        blue = 255.0
    bgr = np.clip([blue, green, red], 0, 255) / 255
    return bgr / (bgr @ LUMINANCE_BGR)


def clear_sky_light(elevation_deg):
    """Clear-sky beam and diffuse light for a solar elevation.

    Parameters
    ----------
    elevation_deg : float
        Solar elevation [deg]; negative below the horizon.

    Returns
    -------
    tuple of float
        Beam normal to the sun and diffuse sky light on a horizontal surface, in
        units of the extraterrestrial beam [-].
    """
    if elevation_deg <= 0:
        return 0.0, SKY_AT_SUNSET * math.exp(elevation_deg / TWILIGHT_DECAY_DEG)
    sin_e = math.sin(math.radians(elevation_deg))
    # Kasten and Young's air mass, finite at the horizon.
    air_mass = 1 / (sin_e + 0.50572 * (elevation_deg + 6.07995) ** -1.6364)
    beam = BEAM_TRANSMITTANCE ** (air_mass ** BEAM_AIR_MASS_EXPONENT)
    return beam, SKY_AT_SUNSET + SKY_DIFFUSE_GAIN * sin_e ** SKY_DIFFUSE_EXPONENT


def frame_light(spec):
    """The light of a frame: sun, sky, exposure and white balance.

    Parameters
    ----------
    spec : SceneSpec
        Uses ``hour``, ``day_of_year``, the site, ``overcast`` and
        ``road_bearing_deg``.

    Returns
    -------
    _Light
        Linear BGR light terms, exposure and white balance applied.
    """
    elevation, azimuth = solar_position(spec.hour, spec.day_of_year, spec.latitude_deg,
                                        spec.longitude_deg, spec.utc_offset_h)
    beam, diffuse = clear_sky_light(elevation)
    sin_e = max(math.sin(math.radians(elevation)), 0.0)
    overcast = spec.overcast
    sun = (1 - overcast) * beam
    sky = (1 - overcast) * diffuse + overcast * OVERCAST_TRANSMISSION * (beam * sin_e
                                                                           + diffuse)
    reference_beam, reference_diffuse = clear_sky_light(REFERENCE_ELEVATION_DEG)
    reference = (reference_beam * math.sin(math.radians(REFERENCE_ELEVATION_DEG))
                 + reference_diffuse)
    gain = min((reference / (sun * sin_e + sky)) ** AUTO_EXPOSURE_EXPONENT,
               MAX_EXPOSURE_GAIN)
    exposure = EXPOSURE_WHITE / reference * gain
    white = kelvin_to_bgr(WHITE_BALANCE_K)
    sun_cct = np.interp(elevation, *zip(*SUN_CCT_BY_ELEVATION))
    clear_cct = np.interp(elevation, *zip(*SKY_CCT_BY_ELEVATION))
    sky_colour = ((1 - overcast) * kelvin_to_bgr(clear_cct)
                  + overcast * kelvin_to_bgr(OVERCAST_CCT_K)) / white
    # The horizon is paler than the zenith, and takes the sun's tint when it is low.
    horizon_colour = ((1 - HORIZON_SUN_TINT) * sky_colour
                      + HORIZON_SUN_TINT * kelvin_to_bgr(sun_cct) / white)
    # Seen directly, a clear sky is far more saturated than the light it sheds.
    zenith_colour = sky_colour ** (1 + (CLEAR_SKY_SATURATION - 1) * (1 - overcast))
    zenith_colour /= zenith_colour @ LUMINANCE_BGR
    zenith = (1 - overcast) * CLEAR_SKY_ZENITH + overcast * OVERCAST_SKY_RADIANCE
    horizon = (1 - overcast) * CLEAR_SKY_HORIZON + overcast * OVERCAST_SKY_RADIANCE
    relative_bearing = math.radians(azimuth - spec.road_bearing_deg)
    cos_e = math.cos(math.radians(elevation))
    direction = np.array([cos_e * math.sin(relative_bearing),
                          cos_e * math.cos(relative_bearing),
                          math.sin(math.radians(elevation))])
    return _Light(elevation_deg=elevation, azimuth_deg=azimuth, sun_direction=direction,
                  sun_bgr=sun * exposure * kelvin_to_bgr(sun_cct) / white,
                  sky_bgr=sky * exposure * sky_colour,
                  zenith_bgr=sky * exposure * zenith * zenith_colour,
                  horizon_bgr=sky * exposure * horizon * horizon_colour,
                  gain=gain)


# === Camera ====================================================================

def camera_intrinsics(spec):
    """Pinhole camera matrix K: square pixels, principal point at the centre.

    Parameters
    ----------
    spec : SceneSpec
        Uses the image size and ``horizontal_fov_deg``.

    Returns
    -------
    numpy.ndarray
        3x3 camera matrix [px].
    """
    half_fov = math.radians(spec.horizontal_fov_deg) / 2
    focal = spec.image_width_px / 2 / math.tan(half_fov)
    return np.array([[focal, 0.0, (spec.image_width_px - 1) / 2],
                     [0.0, focal, (spec.image_height_px - 1) / 2],
                     [0.0, 0.0, 1.0]])


def camera_rotation(spec):
    """Rotation from road to camera axes (x right, y down, z forward).

    Parameters
    ----------
    spec : SceneSpec
        Uses ``camera_pitch_deg`` and ``camera_yaw_deg``.

    Returns
    -------
    numpy.ndarray
        3x3 rotation whose rows are the camera axes in road coordinates [-].
    """
    pitch = math.radians(spec.camera_pitch_deg)
    yaw = math.radians(spec.camera_yaw_deg)
    forward = np.array([math.sin(yaw) * math.cos(pitch),
                        math.cos(yaw) * math.cos(pitch), -math.sin(pitch)])
    right = np.array([math.cos(yaw), -math.sin(yaw), 0.0])
    down = np.cross(forward, right)
    return np.stack([right, down, forward])


def camera_centre_m(spec):
    """Camera position in road coordinates [m]."""
    return np.array([spec.camera_offset_m, 0.0, spec.camera_height_m])


def project_points(spec, points_m):
    """Pixel positions and depths of 3-D points.

    Parameters
    ----------
    spec : SceneSpec
        The camera.
    points_m : array_like
        Nx3 points in road coordinates [m].

    Returns
    -------
    tuple of numpy.ndarray
        Nx2 pixel coordinates [px] and N depths along the optical axis [m].
    """
    camera = (camera_rotation(spec) @ (np.asarray(points_m, float)
                                       - camera_centre_m(spec)).T)
    pixels = camera_intrinsics(spec) @ camera
    return (pixels[:2] / pixels[2]).T, camera[2]


def road_to_image_homography(spec):
    """Homography from road-plane coordinates [m] to pixels [px]: K [r1 r2 t].

    Parameters
    ----------
    spec : SceneSpec
        The camera.

    Returns
    -------
    numpy.ndarray
        3x3 homography, normalised to a unit bottom-right element.
    """
    rotation = camera_rotation(spec)
    translation = -rotation @ camera_centre_m(spec)
    homography = camera_intrinsics(spec) @ np.column_stack(
        [rotation[:, 0], rotation[:, 1], translation])
    return homography / homography[2, 2]


def pixel_rays(spec):
    """Direction in road coordinates of the ray through every pixel.

    Parameters
    ----------
    spec : SceneSpec
        The camera.

    Returns
    -------
    tuple of numpy.ndarray
        Three HxW float32 arrays, the x, y and z components (not normalised) [-].
    """
    to_road = camera_rotation(spec).T @ np.linalg.inv(camera_intrinsics(spec))
    u = np.arange(spec.image_width_px, dtype=np.float32)[None, :]
    v = np.arange(spec.image_height_px, dtype=np.float32)[:, None]
    return tuple(np.float32(row[0]) * u + np.float32(row[1]) * v + np.float32(row[2])
                 for row in to_road)


def rendered_stretch_m(spec):
    """Along-road extent of the detailed road texture.

    It starts just before the nearest ground seen by a frame corner and runs for
    ``visible_road_length_m``.

    Parameters
    ----------
    spec : SceneSpec
        The camera and road.

    Returns
    -------
    tuple of float
        (start, end) along the road [m].
    """
    start = float(_ground_y_of_corners(spec).min()) - NEAR_MARGIN_M
    return start, start + spec.visible_road_length_m


def _ground_y_of_corners(spec):
    """Along-road position [m] of the ground seen by each frame corner that sees it."""
    w, h = spec.image_width_px - 1, spec.image_height_px - 1
    corners = np.array([[0, 0, 1], [w, 0, 1], [0, h, 1], [w, h, 1]], float).T
    rays = camera_rotation(spec).T @ np.linalg.inv(camera_intrinsics(spec)) @ corners
    down = rays[2] < -HORIZON_EPSILON
    return spec.camera_height_m / -rays[2, down] * rays[1, down]


# === Road texture ==============================================================

def _texture_frame(spec, stretch):
    """Texture size and the map from road metres to texel (column, row)."""
    half = spec.road_width_m / 2 + BANK_WIDTH_M
    columns = int(round(2 * half * TEXTURE_PX_PER_M)) + 1
    rows = int(round((stretch[1] - stretch[0]) * TEXTURE_PX_PER_M)) + 1
    to_texel = np.array([[TEXTURE_PX_PER_M, 0.0, half * TEXTURE_PX_PER_M],
                         [0.0, TEXTURE_PX_PER_M, -stretch[0] * TEXTURE_PX_PER_M],
                         [0.0, 0.0, 1.0]])
    return (rows, columns), to_texel


def fractal_noise(rng, shape, px_per_m, octaves):
    """Sum of smooth random fields of several feature sizes.

    Each octave is white noise on a grid :data:`NOISE_SUBCELLS` times finer than its
    feature size, Gaussian-smoothed to that size, scaled to unit variance and
    upsampled. Bicubic upsampling of noise on a grid of the feature size itself
    would leave the grid in the spectrum: side lobes at about 1.5 / feature size,
    narrow enough to pass for ripples (0.4 m ones from 0.6 m relief).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the noise.
    shape : tuple of int
        Output (rows, columns).
    px_per_m : float
        Output resolution [px/m].
    octaves : sequence of (float, float)
        (feature size [m], standard deviation); feature size 0 is per-pixel noise.

    Returns
    -------
    numpy.ndarray
        float32 field of ``shape``.
    """
    field = np.zeros(shape, np.float32)
    for size_m, amplitude in octaves:
        if size_m == 0:
            field += amplitude * rng.standard_normal(shape, dtype=np.float32)
            continue
        cell = size_m * px_per_m / NOISE_SUBCELLS
        grid = rng.standard_normal((int(shape[0] / cell) + 3 * NOISE_SUBCELLS,
                                    int(shape[1] / cell) + 3 * NOISE_SUBCELLS),
                                   dtype=np.float32)
        # A Gaussian of sigma = size / pi has fallen to exp(-2) at wavelength = size.
        grid = cv2.GaussianBlur(grid, (0, 0), NOISE_SUBCELLS / math.pi,
                                borderType=cv2.BORDER_REFLECT)
        grid /= max(float(grid.std()), 1e-12)
        field += amplitude * cv2.resize(grid, (shape[1], shape[0]),
                                        interpolation=cv2.INTER_CUBIC)
    return field


def _smoothstep(t):
    """Hermite step from 0 (t <= 0) to 1 (t >= 1)."""
    t = np.clip(t, 0, 1)
    return t * t * (3 - 2 * t)


def wheel_path_positions_m(spec):
    """Lateral positions of the wheel paths [m]: a pair per lane at the car gauge.

    Parameters
    ----------
    spec : SceneSpec
        Uses ``tire_track_count`` and ``road_width_m``.

    Returns
    -------
    list of float
        Centre x of each wheel path [m].
    """
    lanes = math.ceil(spec.tire_track_count / 2)
    centres = [-spec.road_width_m / 2 + (i + 0.5) * spec.road_width_m / lanes
               for i in range(lanes)]
    paths = [c + side * WHEEL_GAUGE_M / 2 for c in centres for side in (-1, 1)]
    return paths[:spec.tire_track_count]


def ripple_factors(spec, x_m, y_m, rng):
    """The ripples' height and trough darkening as products of row and column factors.

    The crest profile varies along the road only, the envelope is a taper along it
    times a taper and crest-height variation across it, so the RxC fields are
    ``height = amplitude * (along * across) * profile`` and ``albedo = 1 - darkening
    * (along * across) * trough_rows``, formed texel by texel in the lighting kernel.

    Parameters
    ----------
    spec : SceneSpec
        Uses the ripple fields and ``road_width_m``.
    x_m, y_m : numpy.ndarray
        Texel x (1xC) and y (Rx1) coordinates [m].
    rng : numpy.random.Generator
        Source of the phase wander and crest-height variation.

    Returns
    -------
    _Ripples
        See :class:`_Ripples`.
    """
    wavenumber = 2 * math.pi / spec.ripple_wavelength_m
    wander = RIPPLE_PHASE_WANDER_RAD * fractal_noise(
        rng, (y_m.shape[0], 1), TEXTURE_PX_PER_M, ((RIPPLE_PHASE_WANDER_SCALE_M, 1.0),))
    phase = np.float32(wavenumber) * y_m + np.float32(spec.ripple_phase_rad) + wander
    profile = np.sin(phase) + RIPPLE_SKEW * np.sin(2 * phase)
    start, end = spec.ripple_stretch_m or (-math.inf, math.inf)
    along = (_smoothstep((y_m - start) / RIPPLE_TAPER_M)
             * _smoothstep((end - y_m) / RIPPLE_TAPER_M))
    across = (_smoothstep((spec.road_width_m / 2 - np.abs(x_m)) / RIPPLE_EDGE_TAPER_M)
              * (1 + RIPPLE_ACROSS_VARIATION * fractal_noise(
                  rng, (1, x_m.shape[1]), TEXTURE_PX_PER_M,
                  ((RIPPLE_ACROSS_SCALE_M, 1.0),))))
    # Slope amplitude of the fundamental is amplitude * wavenumber.
    amplitude = spec.ripple_contrast * RIPPLE_MAX_SLOPE / wavenumber
    return _Ripples(
        along=along[:, 0].astype(np.float32), across=across[0].astype(np.float32),
        profile=profile[:, 0], amplitude_m=np.float32(amplitude),
        darkening=np.float32(spec.ripple_contrast * RIPPLE_TROUGH_DARKENING / 2),
        trough_rows=(1 - profile / (1 + RIPPLE_SKEW))[:, 0])


def irregular_ripples(spec, x_m, y_m, regular, rng):
    """Relief and albedo factor of irregular washboard, texel by texel.

    The regular train's envelope (``regular``: its tapers along and across the
    road, and its amplitude and darkening) is kept; the phase gains a wander along
    the road and a bend across it, and the envelope breaks into patches, each
    scaled by ``ripple_irregularity``.

    Parameters
    ----------
    spec : SceneSpec
        Uses the ripple fields.
    x_m, y_m : numpy.ndarray
        Texel x (1xC) and y (Rx1) coordinates [m].
    regular : _Ripples
        :func:`ripple_factors` of the spec.
    rng : numpy.random.Generator
        Source of the irregularity.

    Returns
    -------
    tuple of numpy.ndarray
        RxC float32 ripple height [m] and albedo factor [-].
    """
    irregularity = np.float32(spec.ripple_irregularity)
    rows, columns = y_m.shape[0], x_m.shape[1]
    wavenumber = np.float32(2 * math.pi / spec.ripple_wavelength_m)
    wander = irregularity * IRREGULAR_WANDER_RAD * fractal_noise(
        rng, (rows, 1), TEXTURE_PX_PER_M, ((IRREGULAR_WANDER_SCALE_M, 1.0),))
    bend = irregularity * CREST_BEND_RAD * fractal_noise(
        rng, (rows, columns), TEXTURE_PX_PER_M, ((CREST_BEND_SCALE_M, 1.0),))
    breaks = road_surfaces.patches(rng, (rows, columns), TEXTURE_PX_PER_M, 0.5,
                                   ((CREST_BREAK_SCALE_M, 1.0),), 1.0, fractal_noise)
    phase = wavenumber * y_m + np.float32(spec.ripple_phase_rad) + wander + bend
    profile = np.sin(phase) + RIPPLE_SKEW * np.sin(2 * phase)
    envelope = (regular.along[:, None] * regular.across[None, :]
                * (1 - irregularity * CREST_BREAK_DEPTH * breaks))
    relief = regular.amplitude_m * envelope * profile
    darkening = 1 - regular.darkening * envelope * (1 - profile / (1 + RIPPLE_SKEW))
    return relief.astype(np.float32), darkening.astype(np.float32)


def marking_paint(spec, x_m, y_m, rng):
    """Where the lane markings' paint shows through the snow.

    Parameters
    ----------
    spec : SceneSpec
        Uses ``road_width_m``.
    x_m, y_m : numpy.ndarray
        Texel x (1xC) and y (Rx1) coordinates [m].
    rng : numpy.random.Generator
        Source of the snow cover on the paint.

    Returns
    -------
    numpy.ndarray
        RxC float32 paint coverage [-], 0 to 1.
    """
    edge = spec.road_width_m / 2 - EDGE_LINE_INSET_M
    half = MARKING_WIDTH_M / 2
    soft = 1 / TEXTURE_PX_PER_M
    lines = (_smoothstep((half - np.abs(np.abs(x_m) - edge)) / soft)
             + _smoothstep((half - np.abs(x_m)) / soft)
             * (np.mod(y_m, CENTRE_DASH_M + CENTRE_GAP_M) < CENTRE_DASH_M))
    cover = fractal_noise(rng, (y_m.shape[0], x_m.shape[1]), TEXTURE_PX_PER_M,
                          PAINT_WEAR_OCTAVES)
    exposed = cover > np.quantile(cover[::16, ::16], PAINT_SNOW_COVER)
    return (lines * exposed).astype(np.float32)


def place_vehicles(spec, stretch, rng):
    """Vehicles at random slots in the two lanes.

    Parameters
    ----------
    spec : SceneSpec
        Uses ``vehicle_count`` and ``road_width_m``.
    stretch : tuple of float
        Rendered road (start, end) [m].
    rng : numpy.random.Generator
        Source of positions, shapes and colours.

    Returns
    -------
    list of _Vehicle
        At most one vehicle per slot; fewer than asked if the road is short.
    """
    first = stretch[0] + VEHICLE_NEAR_M
    last = stretch[0] + VEHICLE_FAR_FRACTION * spec.visible_road_length_m
    per_lane = max(int((last - first) / VEHICLE_SLOT_M), 0)
    slots = rng.permutation(2 * per_lane)[:spec.vehicle_count]
    vehicles = []
    for slot in slots:
        lane, index = divmod(int(slot), per_lane)
        length, width, height, clearance = VEHICLE_SHAPES_M[
            rng.integers(len(VEHICLE_SHAPES_M))]
        jitter = rng.uniform(0, VEHICLE_SLOT_M - length)
        vehicles.append(_Vehicle(
            x_m=((lane - 0.5) * spec.road_width_m / 2
                 + rng.normal(0, VEHICLE_LANE_JITTER_M)),
            y_m=first + index * VEHICLE_SLOT_M + jitter + length / 2,
            length_m=length, width_m=width, height_m=height, clearance_m=clearance,
            albedo_bgr=VEHICLE_ALBEDOS_BGR[rng.integers(len(VEHICLE_ALBEDOS_BGR))]))
    return vehicles


def _footprint_m(vehicle, margin_m=0.0):
    """4x2 corners of a vehicle's footprint [m]."""
    dx = vehicle.width_m / 2 + margin_m
    dy = vehicle.length_m / 2 + margin_m
    x, y = vehicle.x_m, vehicle.y_m
    return np.array([[x - dx, y - dy], [x + dx, y - dy], [x + dx, y + dy],
                     [x - dx, y + dy]])


def shadow_masks(spec, stretch, light, vehicles, shape):
    """Cast shadows and sky occlusion on the road texture.

    Parameters
    ----------
    spec : SceneSpec
        Uses ``pole_distance_m``, ``tree_shadow_cover`` and ``road_width_m``.
    stretch : tuple of float
        Rendered road (start, end) [m].
    light : _Light
        Sun direction.
    vehicles : list of _Vehicle
        Vehicles on the road.
    shape : tuple of int
        Texture (rows, columns).

    Returns
    -------
    tuple
        Cast shadow of the pole and vehicles (1: no direct sun) and sky occlusion,
        RxC float32 [-]; the occlusion is None without vehicles (it would be 0
        everywhere). The banks' shadows are :func:`bank_shadow_bounds`.
    """
    # Drawn at MASK_PX_PER_M and upsampled: soft shadows need no finer grid.
    scale = MASK_PX_PER_M / TEXTURE_PX_PER_M
    small = (int(shape[0] * scale) + 1, int(shape[1] * scale) + 1)
    half = spec.road_width_m / 2 + BANK_WIDTH_M
    to_mask = np.array([[MASK_PX_PER_M, 0.0, half * MASK_PX_PER_M],
                        [0.0, MASK_PX_PER_M, -stretch[0] * MASK_PX_PER_M]])

    def mask_vertices(points_m):
        pixels = np.column_stack([points_m, np.ones(len(points_m))]) @ to_mask.T
        return np.round(pixels * (1 << DRAW_SHIFT_BITS)).astype(np.int32)

    shadow = np.zeros(small, np.float32)
    occlusion = np.zeros(small, np.float32)
    sun = light.sun_direction
    if sun[2] > 0:
        horizontal = np.hypot(sun[0], sun[1])
        away = -sun[:2] / horizontal           # direction shadows point along
        per_height = horizontal / sun[2]       # shadow length per height [m/m]
        if spec.pole_distance_m is not None:
            foot = _pole_foot_m(spec)[:2]
            tip = foot + away * min(POLE_HEIGHT_M * per_height, MAX_SHADOW_LENGTH_M)
            side = np.array([-away[1], away[0]]) * POLE_DIAMETER_M / 2
            cv2.fillConvexPoly(shadow, mask_vertices(np.array(
                [foot - side, foot + side, tip + side, tip - side])), 1.0, cv2.LINE_8,
                DRAW_SHIFT_BITS)
        for vehicle in vehicles:
            footprint = _footprint_m(vehicle)
            offset = away * min(vehicle.height_m * per_height, MAX_SHADOW_LENGTH_M)
            hull = cv2.convexHull(np.vstack([footprint, footprint + offset])
                                  .astype(np.float32))[:, 0]
            cv2.fillConvexPoly(shadow, mask_vertices(hull), 1.0, cv2.LINE_8,
                               DRAW_SHIFT_BITS)
        if spec.tree_shadow_cover > 0:
            shadow = np.maximum(shadow, road_surfaces.canopy_shadow(
                _sub_stream(spec, SUB_STREAM_CANOPY), small, MASK_PX_PER_M,
                spec.tree_shadow_cover, fractal_noise))
    for vehicle in vehicles:
        cv2.fillConvexPoly(occlusion, mask_vertices(
            _footprint_m(vehicle, VEHICLE_OCCLUSION_MARGIN_M)), 1.0, cv2.LINE_8,
            DRAW_SHIFT_BITS)
    # Texel (c, r) lies at mask (c, r) * scale exactly.
    upsample = np.array([[scale, 0.0, 0.0], [0.0, scale, 0.0]])
    size = (shape[1], shape[0])
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP

    def to_texture(mask, blur_px):
        return cv2.warpAffine(cv2.GaussianBlur(mask, (0, 0), blur_px), upsample, size,
                              flags=flags, borderMode=cv2.BORDER_REPLICATE)

    shadow = to_texture(shadow, PENUMBRA_M * MASK_PX_PER_M)
    if vehicles:
        occlusion = to_texture(occlusion, VEHICLE_OCCLUSION_MARGIN_M * MASK_PX_PER_M / 2)
    else:
        occlusion = None
    return shadow, occlusion


def _fence_x_m(spec):
    """Across-road position of the fence line [m]: beyond the right road edge."""
    return spec.road_width_m / 2 + road_surfaces.FENCE_SETBACK_M


def _fence_picket_share(spec):
    """Picket width over spacing of the spec's fence [-], fixed by the scene's seed."""
    return float(_sub_stream(spec, SUB_STREAM_FENCE).uniform(
        *road_surfaces.FENCE_PICKET_SHARE))


def _fence_shadow(spec, light, surface):
    """The fence's shadow on the road texture (RxC) [-], zero without direct sun."""
    sun = light.sun_direction
    if sun[2] <= 0:
        return np.zeros(surface.shape, np.float32)
    horizontal = np.hypot(sun[0], sun[1])
    return road_surfaces.fence_shadow(
        surface.x_m, surface.y_m, -sun[:2] / horizontal, horizontal / sun[2],
        _fence_x_m(spec), spec.fence_post_spacing_m, _fence_picket_share(spec),
        PENUMBRA_M)


def bank_shadow_bounds(light, edges_m):
    """Where a low sun throws a snowbank's shadow onto the road, row by row.

    A bank is a ridge along the road, so its shadow is found in the plane across the
    road: the lower slope and the road up to the farthest reach of any point of the
    profile. The rest of the slope is shaded by its own normal (the cosine term).

    Parameters
    ----------
    light : _Light
        Sun direction.
    edges_m : tuple of numpy.ndarray
        Left and right road-edge x (bank toes) for every texture row (Rx1) [m].

    Returns
    -------
    tuple of numpy.ndarray
        Per row (R), the x [m] after which and before which (both exclusive) the
        road lies in the bank's shadow; an empty interval when the sun is down.
    """
    sun = light.sun_direction
    if sun[2] <= 0:
        empty = np.zeros(edges_m[0].shape[0], np.float32)
        return empty, empty
    cotangent = abs(sun[0]) / sun[2]   # of the sun's elevation across the road
    # The point of the bank profile (at fraction `rise` up the slope) whose shadow
    # reaches farthest past the toe: everything between it and that reach is shaded.
    rise = np.linspace(0, 1, 33)
    reach_by_point = BANK_HEIGHT_M * _smoothstep(rise) * cotangent - rise * BANK_RISE_M
    occluder = int(np.argmax(reach_by_point))
    reach = float(reach_by_point[occluder])
    back = float(rise[occluder]) * BANK_RISE_M
    if sun[0] < 0:   # sun on the left: the left bank shades the road
        return (edges_m[0] - back)[:, 0], (edges_m[0] + reach)[:, 0]
    return (edges_m[1] - reach)[:, 0], (edges_m[1] + back)[:, 0]


def _texel_column(shape, x_m):
    """Index of the texel column nearest ``x_m`` [m]."""
    return int(round(x_m * TEXTURE_PX_PER_M + (shape[1] - 1) / 2))


def _texel_x_m(shape):
    """x [m] of every texel column (1xC)."""
    half = (shape[1] - 1) / TEXTURE_PX_PER_M / 2
    return np.linspace(-half, half, shape[1], dtype=np.float32)[None, :]


def snow_surface(spec, stretch):
    """The fixed snow surface of a camera: relief, albedo, tire tracks and paint.

    Everything here follows from ``snow_texture_seed``, ``snow_roughness``, the road
    and track geometry and the rendered stretch, none of it from the frame's hour,
    light, vehicles or ripples, so a fixed camera computes it once: the result is
    cached (:data:`CACHE_SIZE` surfaces) and its arrays are read-only.

    Parameters
    ----------
    spec : SceneSpec
        Uses :data:`SURFACE_FIELDS`.
    stretch : tuple of float
        Rendered road (start, end) [m].

    Returns
    -------
    _Surface
        See :class:`_Surface`.
    """
    return _snow_surface(_only(spec, SURFACE_FIELDS), tuple(stretch))


@functools.lru_cache(maxsize=CACHE_SIZE)
def _snow_surface(spec, stretch):
    """:func:`snow_surface` on a spec reduced to :data:`SURFACE_FIELDS` (the key)."""
    shape, to_texel = _texture_frame(spec, stretch)
    rng = np.random.default_rng((spec.snow_texture_seed, STREAM_TEXTURE))
    x_m = _texel_x_m(shape)
    y_m = (stretch[0]
           + np.arange(shape[0], dtype=np.float32) / TEXTURE_PX_PER_M)[:, None]
    wander = ((ROAD_EDGE_WANDER_SCALE_M, ROAD_EDGE_WANDER_M),)
    edges = tuple(side * spec.road_width_m / 2
                  + fractal_noise(rng, (shape[0], 1), TEXTURE_PX_PER_M, wander)
                  for side in (-1, 1))
    outside = np.maximum(edges[0] - x_m, x_m - edges[1])   # distance onto a bank [m]
    bank = _smoothstep(outside / BANK_RISE_M)
    road_share = None
    no_tint = np.ones(3, np.float32)
    road_bgr = verge_bgr = no_tint
    if spec.surface_material == "snow":
        height = BANK_HEIGHT_M * bank + spec.snow_roughness * fractal_noise(
            rng, shape, TEXTURE_PX_PER_M, SNOW_RELIEF_OCTAVES)
        albedo = (ROAD_SNOW_ALBEDO + (BANK_SNOW_ALBEDO - ROAD_SNOW_ALBEDO)
                  * _smoothstep(outside / BANK_ALBEDO_BLEND_M + 0.5))
        albedo *= 1 + spec.snow_roughness * fractal_noise(rng, shape, TEXTURE_PX_PER_M,
                                                          SNOW_ALBEDO_OCTAVES)
    else:
        height, albedo, road_share = _bare_road(spec, shape, x_m, y_m, outside)
        height += BANK_HEIGHT_M * bank
        road_bgr = road_surfaces.unit_luminance_bgr(
            road_surfaces.MATERIALS[spec.surface_material].bgr, LUMINANCE_BGR)
        verge_bgr = road_surfaces.unit_luminance_bgr(road_surfaces.VERGE.bgr,
                                                     LUMINANCE_BGR)
    on_road = (road_share if road_share is not None
               else 1 - _smoothstep(outside / BANK_ALBEDO_BLEND_M + 0.5))
    height, albedo = _patterns(spec, stretch, shape, x_m, y_m, on_road, height, albedo)
    track_half = spec.tire_track_width_m / 2 + TRACK_EDGE_M / 2
    for centre in wheel_path_positions_m(spec):
        meander = fractal_noise(rng, (shape[0], 1), TEXTURE_PX_PER_M,
                                ((TRACK_MEANDER_SCALE_M, TRACK_MEANDER_M),))
        # Only the columns the track can reach: a track is narrow, the texture wide.
        # Four standard deviations of meander: nothing is cut.
        reach = track_half + TRACK_EDGE_M + 4 * TRACK_MEANDER_M
        columns = np.s_[max(_texel_column(shape, centre - reach), 0):
                        _texel_column(shape, centre + reach) + 1]
        offset = np.abs(x_m[:, columns] - centre - meander)
        albedo[:, columns] *= 1 - spec.tire_track_darkness * _smoothstep(
            (track_half - offset) / TRACK_EDGE_M)
    paint = None
    if spec.lane_markings:
        paint = marking_paint(spec, x_m, y_m, np.random.default_rng(
            (spec.snow_texture_seed, STREAM_TEXTURE, 2)))
    painted = _painted_patterns(spec, stretch, x_m, y_m)
    if painted is not None:
        if spec.surface_material == "snow":
            # Snow lies on the paint in patches, as on the lane markings.
            cover = fractal_noise(_sub_stream(spec, SUB_STREAM_PAINT_COVER), shape,
                                  TEXTURE_PX_PER_M, PAINT_WEAR_OCTAVES)
            painted *= cover > np.quantile(cover[::16, ::16], PAINT_SNOW_COVER)
        paint = painted if paint is None else np.maximum(paint, painted)
    return _Surface(
        shape=shape, to_texel=_readonly(to_texel), x_m=_frozen(x_m), y_m=_frozen(y_m),
        edges_m=tuple(_frozen(edge) for edge in edges), height_m=_frozen(height),
        albedo=_frozen(albedo), paint=None if paint is None else _frozen(paint),
        road_share=None if road_share is None else _frozen(road_share),
        road_bgr=_frozen(road_bgr), verge_bgr=_frozen(verge_bgr))


#: Streams of the fixed scene's optional surface parts (with STREAM_TEXTURE and the
#: snow texture seed), apart from the snow's own so that adding one leaves the rest.
(SUB_STREAM_MATERIAL, SUB_STREAM_VERGE, SUB_STREAM_PUDDLES, SUB_STREAM_MARKING,
 SUB_STREAM_RUMBLE, SUB_STREAM_RIDGES, SUB_STREAM_CANOPY, SUB_STREAM_FENCE,
 SUB_STREAM_PAINT_COVER, SUB_STREAM_IRREGULAR) = range(5, 15)


def _sub_stream(spec, sub_stream):
    """The generator of one optional surface part of the fixed scene."""
    return np.random.default_rng((spec.snow_texture_seed, STREAM_TEXTURE, sub_stream))


def _bare_road(spec, shape, x_m, y_m, outside):
    """Relief, albedo and road share of a road without snow, its verges grass."""
    material = road_surfaces.MATERIALS[spec.surface_material]
    road_share = (1 - _smoothstep(outside / BANK_ALBEDO_BLEND_M + 0.5)).astype(np.float32)
    height, albedo = road_surfaces.material_fields(
        material, _sub_stream(spec, SUB_STREAM_MATERIAL), shape, TEXTURE_PX_PER_M,
        spec.snow_roughness, fractal_noise)
    if spec.surface_material in road_surfaces.PAVED:
        joints, shade = road_surfaces.paving_units(
            spec.surface_material, _sub_stream(spec, SUB_STREAM_MATERIAL), x_m, y_m)
        height += joints
        albedo *= shade
    verge_height, verge_albedo = road_surfaces.material_fields(
        road_surfaces.VERGE, _sub_stream(spec, SUB_STREAM_VERGE), shape,
        TEXTURE_PX_PER_M, 0.5, fractal_noise)
    height = road_share * height + (1 - road_share) * verge_height
    albedo = road_share * albedo + (1 - road_share) * verge_albedo
    return height.astype(np.float32), albedo.astype(np.float32), road_share


def _patterns(spec, stretch, shape, x_m, y_m, on_road, height, albedo):
    """Puddles, rumble strips and plough ridges on the road (height, albedo)."""
    half = spec.road_width_m / 2
    if spec.plough_ridge_spacing_m:
        height = height + on_road * road_surfaces.plough_ridges(
            _sub_stream(spec, SUB_STREAM_RIDGES), x_m, y_m, spec.plough_ridge_spacing_m,
            fractal_noise, TEXTURE_PX_PER_M)
    if spec.rumble_strips:
        strips, _ = road_surfaces.rumble_strips(
            spec.rumble_strips, _sub_stream(spec, SUB_STREAM_RUMBLE), x_m, y_m, half,
            *stretch)
        height = height + strips
    if spec.puddle_cover > 0:
        water = on_road * road_surfaces.puddle_mask(
            _sub_stream(spec, SUB_STREAM_PUDDLES), shape, TEXTURE_PX_PER_M,
            spec.puddle_cover, fractal_noise)
        # Water is flat: the relief under it is levelled to the smooth surface.
        smooth = cv2.GaussianBlur(height, (0, 0), 0.5 * TEXTURE_PX_PER_M)
        height = height + water * (smooth - height)
        albedo = albedo + water * (road_surfaces.PUDDLE_ALBEDO - albedo)
    return height.astype(np.float32), albedo.astype(np.float32)


def _painted_patterns(spec, stretch, x_m, y_m):
    """Paint of a crossing, transverse bars or raised rumble strips (RxC), or None."""
    half = spec.road_width_m / 2
    paint = None
    if spec.road_marking:
        paint = road_surfaces.marking_coverage(
            spec.road_marking, _sub_stream(spec, SUB_STREAM_MARKING), x_m, y_m, half,
            stretch[0])
    if spec.rumble_strips == "raised":
        _, bars = road_surfaces.rumble_strips(
            spec.rumble_strips, _sub_stream(spec, SUB_STREAM_RUMBLE), x_m, y_m, half,
            *stretch)
        paint = bars if paint is None else np.maximum(paint, bars)
    return paint


def road_texture(spec, stretch, light, vehicles):
    """The lit road surface in road coordinates.

    Parameters
    ----------
    spec : SceneSpec
        Road, snow, tracks, markings and ripples.
    stretch : tuple of float
        Rendered road (start, end) [m].
    light : _Light
        The frame's light.
    vehicles : list of _Vehicle
        Vehicles, for their shadows and the sky light they block.

    Returns
    -------
    tuple of numpy.ndarray
        RxCx3 float32 linear BGR texture and the 3x3 map from road metres to texels.
    """
    surface = snow_surface(spec, stretch)
    shape = surface.shape
    height = surface.height_m
    ripples = _NO_RIPPLES
    albedo = surface.albedo
    if spec.ripple_wavelength_m and spec.ripple_contrast > 0:
        # Own stream: ripples on or off leave the rest of the surface unchanged.
        ripples = ripple_factors(spec, surface.x_m, surface.y_m, np.random.default_rng(
            (spec.snow_texture_seed, STREAM_TEXTURE, 1)))
        height = np.empty(shape, np.float32)
        if spec.ripple_irregularity > 0:
            # Not a product of row and column factors: the fields are formed here
            # and the kernel lights them as a surface without ripples.
            relief, darkening = irregular_ripples(spec, surface.x_m, surface.y_m, ripples,
                                                  _sub_stream(spec, SUB_STREAM_IRREGULAR))
            height = surface.height_m + relief
            albedo = surface.albedo * darkening
            ripples = _NO_RIPPLES
        else:
            _add_ripples(surface.height_m, ripples.along, ripples.across, ripples.profile,
                         ripples.amplitude_m, height)
    shadow, occlusion = shadow_masks(spec, stretch, light, vehicles, shape)
    if spec.fence_post_spacing_m:
        shadow = np.maximum(shadow, _fence_shadow(spec, light, surface))
    paint = _NO_FIELD if surface.paint is None else surface.paint
    colour = np.empty(shape + (3,), np.float32)
    _light_texels(
        height, albedo, ripples.along, ripples.across, ripples.darkening,
        ripples.trough_rows, paint, _PAINT_ALBEDO_BGR, shadow, surface.x_m[0],
        *bank_shadow_bounds(light, surface.edges_m),
        _NO_FIELD if occlusion is None else occlusion,
        light.sun_direction.astype(np.float32), light.sun_bgr.astype(np.float32),
        light.sky_bgr.astype(np.float32),
        _NO_FIELD if surface.road_share is None else surface.road_share,
        surface.road_bgr, surface.verge_bgr, colour)
    return _uniform_border(colour), surface.to_texel.copy()


@_jit
def _add_ripples(height, along, across, profile, amplitude, out):
    """``out = height + amplitude * (along * across) * profile`` in float32."""
    for r in range(height.shape[0]):
        for c in range(height.shape[1]):
            out[r, c] = height[r, c] + amplitude * (along[r] * across[c]) * profile[r]


@_jit
def _light_texels(height, albedo, along, across, darkening, trough_rows, paint,
                  paint_bgr, shadow, x, bank_after, bank_before, occlusion, sun,
                  sun_bgr, sky_bgr, road_share, road_bgr, verge_bgr, out):
    """Light the snow surface texel by texel, in float32 as the NumPy formulas would.

    Slopes are ``numpy.gradient`` of ``height`` (central differences, one-sided at
    the borders); the cosine of the sun on the surface normal, cut by cast and bank
    shadows, gives the direct light, the sky light is cut under vehicles. Empty
    ``along`` means no ripples, empty ``paint`` no markings, empty ``occlusion`` no
    vehicles, empty ``road_share`` no colour (snow): otherwise the albedo takes
    ``road_bgr`` on the road and ``verge_bgr`` off it, blended by ``road_share``.
    """
    rows, columns = height.shape
    step = np.float32(1 / TEXTURE_PX_PER_M)
    double_step = np.float32(2 / TEXTURE_PX_PER_M)
    rippled, painted, occluded = along.size > 0, paint.size > 0, occlusion.size > 0
    tinted = road_share.size > 0
    slope_x = np.empty(columns, np.float32)
    for r in range(rows):
        above, below = max(r - 1, 0), min(r + 1, rows - 1)
        dy = double_step if 0 < r < rows - 1 else step
        slope_x[0] = (height[r, 1] - height[r, 0]) / step
        slope_x[columns - 1] = (height[r, columns - 1] - height[r, columns - 2]) / step
        for c in range(1, columns - 1):
            slope_x[c] = (height[r, c + 1] - height[r, c - 1]) / double_step
        after, before = bank_after[r], bank_before[r]
        for c in range(columns):
            slope_y = (height[below, c] - height[above, c]) / dy
            cosine = ((sun[2] - sun[0] * slope_x[c] - sun[1] * slope_y)
                      / np.sqrt(np.float32(1) + slope_x[c] * slope_x[c]
                                + slope_y * slope_y))
            shade = shadow[r, c]
            if x[c] > after and x[c] < before:
                shade = max(shade, np.float32(1))
            direct = max(cosine, np.float32(0)) * (np.float32(1) - shade)
            base = albedo[r, c]
            if rippled:
                base = base * (np.float32(1) - darkening * (along[r] * across[c])
                               * trough_rows[r])
            skylit = np.float32(1)
            if occluded:
                skylit = np.float32(1) - np.float32(VEHICLE_OCCLUSION) * occlusion[r, c]
            for k in range(3):
                surface = base
                if tinted:
                    surface = base * (verge_bgr[k] + road_share[r, c]
                                      * (road_bgr[k] - verge_bgr[k]))
                if painted:
                    surface = surface + paint[r, c] * (paint_bgr[k] - surface)
                out[r, c, k] = surface * (skylit * sky_bgr[k] + direct * sun_bgr[k])


def _uniform_border(texture):
    """Blend the texture's far rows and side columns to their means.

    warpPerspective replicates the border into the distance and beyond the banks;
    uniform border texels make that replicated far field smooth instead of streaked.
    """
    blend = int(BORDER_BLEND_M * TEXTURE_PX_PER_M)
    ramp = np.linspace(0, 1, blend, dtype=np.float32)
    far = texture[-blend:]
    _blend_towards(far, ramp, np.ones(far.shape[1], np.float32),
                   far.mean(axis=0, keepdims=True))
    for columns, weights in ((np.s_[:blend], ramp[::-1]), (np.s_[-blend:], ramp)):
        side = texture[:, columns]
        _blend_towards(side, np.ones(side.shape[0], np.float32),
                       np.ascontiguousarray(weights),
                       side.mean(axis=(0, 1), keepdims=True))
    return texture


@_jit
def _blend_towards(block, row_weights, column_weights, mean):
    """``block += weight * (mean - block)`` in float32, the weight a row or column one.

    ``mean`` broadcasts over the rows, or over rows and columns; exactly one of the
    weights is all ones (so the product is the other weight, exactly).
    """
    for r in range(block.shape[0]):
        for c in range(block.shape[1]):
            weight = row_weights[r] * column_weights[c]
            target = mean[0, min(c, mean.shape[1] - 1)]
            for k in range(block.shape[2]):
                block[r, c, k] += weight * (target[k] - block[r, c, k])


# === Warping and background ======================================================

def mip_plan(texel_to_image, ground, size, texture_rows):
    """Which mipmap level covers which pixels, for a fixed camera and texture frame.

    Each pixel of the ground blends the two levels around log2 of its foreshortening
    along the road (texture rows per pixel step), found from the warp's Jacobian.

    Parameters
    ----------
    texel_to_image : numpy.ndarray
        3x3 homography from texel (column, row) to pixels.
    ground : numpy.ndarray
        HxW bool, pixels whose ray meets the ground.
    size : tuple of int
        Frame (width, height) [px].
    texture_rows : int
        Rows of the level-0 texture.

    Returns
    -------
    tuple of _MipLevel
        The levels that cover any pixel, in increasing level; the last one is the
        deepest level :func:`warp_mipmapped` has to build.
    """
    to_texel = np.linalg.inv(texel_to_image)
    u = np.arange(size[0], dtype=np.float32)[None, :]
    v = np.arange(size[1], dtype=np.float32)[:, None]
    row = to_texel[1].astype(np.float32)
    depth = to_texel[2].astype(np.float32)
    numerator = row[0] * u + row[1] * v + row[2]
    w = np.where(ground, depth[0] * u + depth[1] * v + depth[2], 1)
    # Texture rows per pixel step along u and v: the foreshortening along the road.
    rows_per_u = (row[0] * w - numerator * depth[0]) / (w * w)
    rows_per_v = (row[1] * w - numerator * depth[1]) / (w * w)
    level = np.clip(np.log2(np.maximum(np.hypot(rows_per_u, rows_per_v), 1)), 0,
                    MIP_LEVELS - 1)
    level[~ground] = -2   # off the ground: no level gets any weight
    levels = []
    rows = texture_rows
    from_level = np.eye(3)   # level-k texel to level-0 texel
    for k in range(MIP_LEVELS):
        if k:
            half_rows = max((rows + 1) // 2, 1)
            factor = rows / half_rows
            # cv2.resize aligns pixel centres: row = (new_row + 0.5) * factor - 0.5.
            from_level = from_level @ np.array([[1.0, 0, 0],
                                                [0, factor, 0.5 * factor - 0.5],
                                                [0, 0, 1]])
            rows = half_rows
        weight = np.maximum(1 - np.abs(level - k), 0)
        used_rows = np.flatnonzero(weight.any(axis=1))
        if used_rows.size == 0:
            continue
        used_columns = np.flatnonzero(weight.any(axis=0))
        top, bottom = int(used_rows[0]), int(used_rows[-1] + 1)
        left, right = int(used_columns[0]), int(used_columns[-1] + 1)
        to_window = np.array([[1.0, 0, -left], [0, 1, -top], [0, 0, 1]])
        levels.append(_MipLevel(
            level=k, window=np.s_[top:bottom, left:right],
            size=(right - left, bottom - top),
            texel_to_window=_readonly(to_window @ texel_to_image @ from_level),
            weight=_frozen(np.ascontiguousarray(weight[top:bottom, left:right, None]))))
    return tuple(levels)


def warp_mipmapped(texture, plan, size):
    """Warp the texture into the frame, averaging it along y where foreshortened.

    Parameters
    ----------
    texture : numpy.ndarray
        RxCx3 float32 texture.
    plan : tuple of _MipLevel
        The camera's :func:`mip_plan` for this texture frame.
    size : tuple of int
        Frame (width, height) [px].

    Returns
    -------
    numpy.ndarray
        HxWx3 float32 ground image (zero off the ground).
    """
    image = np.zeros((size[1], size[0], 3), np.float32)
    level_texture = texture
    built = 0
    for level in plan:
        while built < level.level:
            level_texture = cv2.resize(level_texture, (texture.shape[1],
                                                       max((level_texture.shape[0] + 1)
                                                           // 2, 1)),
                                       interpolation=cv2.INTER_AREA)
            built += 1
        warped = cv2.warpPerspective(level_texture, level.texel_to_window, level.size,
                                     flags=cv2.INTER_LINEAR,
                                     borderMode=cv2.BORDER_REPLICATE)
        _add_weighted(image[level.window], warped, level.weight)
    return image


@_jit
def _add_weighted(image, layer, weight):
    """``image += layer * weight`` in float32 (HxWx3, HxWx3, HxWx1)."""
    for r in range(image.shape[0]):
        for c in range(image.shape[1]):
            for k in range(3):
                image[r, c, k] += layer[r, c, k] * weight[r, c, 0]


def treeline_heights_m(rng, span_m):
    """Tree-top height along the treeline: conifer spires on a wavy skyline.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the skyline.
    span_m : float
        Half-width of the treeline [m]; sampled at :data:`TREELINE_PX_PER_M`.

    Returns
    -------
    numpy.ndarray
        Heights [m] at x = -span_m ... span_m.
    """
    samples = int(2 * span_m * TREELINE_PX_PER_M) + 1
    low, high = TREE_HEIGHT_M
    skyline = fractal_noise(rng, (1, samples), TREELINE_PX_PER_M,
                            ((SKYLINE_SCALE_M, 1.0),))[0]
    spacing = TREE_SPACING_M * (1 + TREE_SPACING_VARIATION * fractal_noise(
        rng, (1, samples), TREELINE_PX_PER_M, ((SKYLINE_SCALE_M / 2, 1.0),))[0])
    # 0 at a tree's tip, 1 midway between two trees.
    from_tip = np.abs(np.mod(np.cumsum(1 / (spacing * TREELINE_PX_PER_M)), 1) - 0.5) * 2
    crowns = low + (high - low) * _smoothstep(0.5 + 0.5 * skyline)
    return crowns * (1 - TREE_TAPER * from_tip)


def treeline(spec, rays, stretch):
    """Where the rays meet the treeline, and the albedo of the trees there.

    Parameters
    ----------
    spec : SceneSpec
        The camera and road.
    rays : tuple of numpy.ndarray
        Ray components (x, y, z) of the pixels, 1-D float32 [-].
    stretch : tuple of float
        Rendered road (start, end) [m].

    Returns
    -------
    tuple of numpy.ndarray
        N bool tree mask, N distance from the camera to the treeline [m] and the
        albedo of each tree pixel [-].
    """
    rx, ry, rz = rays
    norm = np.sqrt(rx * rx + ry * ry + rz * rz)
    # A wall of trees across the view at a fixed y, with a gap for the road.
    wall_y = stretch[1] + TREELINE_BEYOND_ROAD_M
    facing = ry > HORIZON_EPSILON
    reach = np.where(facing, wall_y / np.maximum(ry, HORIZON_EPSILON), 0)
    wall_x = spec.camera_offset_m + reach * rx
    wall_z = spec.camera_height_m + reach * rz
    span = TREELINE_SPAN_FACTOR * wall_y
    rng = np.random.default_rng((spec.snow_texture_seed, STREAM_TEXTURE, 3))
    heights = treeline_heights_m(rng, span)
    column = np.clip(((wall_x + span) * TREELINE_PX_PER_M).astype(np.int32), 0,
                     heights.size - 1)
    trees = (facing & (wall_z >= 0) & (wall_z <= heights[column])
             & (np.abs(wall_x) > spec.road_width_m / 2 + TREE_GAP_M))
    snow = fractal_noise(rng, (int(TREE_HEIGHT_M[1] * TREELINE_PX_PER_M) + 1,
                               heights.size),
                         TREELINE_PX_PER_M, TREE_SNOW_OCTAVES) > TREE_SNOW_THRESHOLD
    row = np.clip((wall_z[trees] * TREELINE_PX_PER_M).astype(np.int32), 0,
                  snow.shape[0] - 1)
    albedo = np.where(snow[row, column[trees]], TREE_SNOW_ALBEDO, TREE_ALBEDO)
    return trees, reach * norm, albedo


def sky_colour(light, rays):
    """Colour of the clear or overcast sky along some rays, the sun's glow included.

    Parameters
    ----------
    light : _Light
        Sky colours and sun direction.
    rays : _SkyRays
        The rays, with their lengths and zenith blends.

    Returns
    -------
    numpy.ndarray
        Nx3 float32 linear BGR colour.
    """
    colour = (light.horizon_bgr * rays.horizon_share
              + light.zenith_bgr * rays.zenith_share).astype(np.float32)
    sun = light.sun_direction.astype(np.float32)
    toward_sun = rays.x * sun[0]
    toward_sun += rays.y * sun[1]
    toward_sun += rays.z * sun[2]
    toward_sun /= rays.norm
    glow = SUN_GLOW_STRENGTH * np.exp((toward_sun - 1) / SUN_GLOW_WIDTH)
    colour += glow[:, None] * light.sun_bgr.astype(np.float32)
    return colour


def tree_colour(light, albedo):
    """Nx3 float32 linear BGR colour of tree pixels of albedo ``albedo`` (Nx1) [-]."""
    tree_light = light.sky_bgr + light.sun_bgr * max(light.sun_direction[2], 0)
    return (albedo * tree_light).astype(np.float32)


def haze_fraction(distance_m, spec):
    """How much of the horizon colour replaces a scene colour at a distance.

    Parameters
    ----------
    distance_m : numpy.ndarray or float
        Distance from the camera [m].
    spec : SceneSpec
        Uses ``snowfall_flakes_per_mpx``: falling snow thickens the haze.

    Returns
    -------
    numpy.ndarray or float
        Fraction [-], 0 (clear) to 1 (all haze).
    """
    extinction = (CLEAR_AIR_EXTINCTION_PER_M
                  + SNOW_EXTINCTION_PER_FLAKE_DENSITY * spec.snowfall_flakes_per_mpx)
    return 1 - np.exp(-np.float32(extinction) * distance_m)


def _haze_colour(colour, distance_m, light, spec):
    """A colour seen through haze at a distance [m]."""
    return colour + haze_fraction(distance_m, spec) * (light.horizon_bgr - colour)


# === Objects ===================================================================

def _fill_polygon(image, spec, points_m, colour):
    """Fill the projection of a convex planar polygon; skip it if near the camera."""
    pixels, depth = project_points(spec, points_m)
    if depth.min() < NEAR_CLIP_M:
        return
    vertices = np.round(pixels * (1 << DRAW_SHIFT_BITS)).astype(np.int32)
    cv2.fillConvexPoly(image, vertices, tuple(float(c) for c in colour), cv2.LINE_8,
                       DRAW_SHIFT_BITS)


def _pole_foot_m(spec):
    """Road coordinates of the foot of the lamp pole [m]."""
    return np.array([spec.road_width_m / 2 + POLE_SETBACK_M, spec.pole_distance_m, 0.0])


def draw_pole(image, spec, light):
    """Draw the lamp pole as a vertical quad facing the camera.

    Parameters
    ----------
    image : numpy.ndarray
        HxWx3 float32 image, drawn on in place.
    spec : SceneSpec
        Uses ``pole_distance_m``.
    light : _Light
        The frame's light.
    """
    foot = _pole_foot_m(spec)
    view = foot[:2] - camera_centre_m(spec)[:2]
    side = np.array([-view[1], view[0], 0.0]) / np.hypot(*view) * POLE_DIAMETER_M / 2
    top = foot + [0.0, 0.0, POLE_HEIGHT_M]
    # A cylinder's lit half faces the sun: half the beam on average.
    colour = POLE_ALBEDO * (light.sky_bgr + HALF_LIT * light.sun_bgr
                            * np.hypot(*light.sun_direction[:2]))
    colour = _haze_colour(colour, np.hypot(*view), light, spec)
    _fill_polygon(image, spec, [foot - side, foot + side, top + side, top - side],
                  colour)


def draw_fence(image, spec, light, stretch):
    """Draw the picket fence: a vertical quad per picket, facing the road.

    Parameters
    ----------
    image : numpy.ndarray
        HxWx3 float32 image, drawn on in place.
    spec : SceneSpec
        Uses ``fence_post_spacing_m``.
    light : _Light
        The frame's light.
    stretch : tuple of float
        Rendered road (start, end) [m]: the fence runs along it.
    """
    spacing = spec.fence_post_spacing_m
    half = 0.5 * _fence_picket_share(spec) * spacing
    x = _fence_x_m(spec)
    # Weathered wood, lit on the face towards the road by sky and a share of sun.
    colour = POLE_ALBEDO * (light.sky_bgr * HALF_LIT + light.sun_bgr
                            * max(-light.sun_direction[0], 0.0))
    first = math.ceil(stretch[0] / spacing)
    # Far to near, so nearer pickets cover farther ones.
    for index in range(math.floor(stretch[1] / spacing), first - 1, -1):
        y = (index + 0.5) * spacing
        corners = [(x, y - half, 0.0), (x, y + half, 0.0),
                   (x, y + half, road_surfaces.FENCE_HEIGHT_M),
                   (x, y - half, road_surfaces.FENCE_HEIGHT_M)]
        _fill_polygon(image, spec, corners, _haze_colour(
            colour, float(np.hypot(x - spec.camera_offset_m, y)), light, spec))


def draw_vehicle(image, spec, light, vehicle):
    """Draw one vehicle: far wheels, the visible faces of its body, near wheels.

    Parameters
    ----------
    image : numpy.ndarray
        HxWx3 float32 image, drawn on in place.
    spec : SceneSpec
        The camera.
    light : _Light
        The frame's light.
    vehicle : _Vehicle
        The vehicle.
    """
    camera = camera_centre_m(spec)
    x0, x1 = vehicle.x_m - vehicle.width_m / 2, vehicle.x_m + vehicle.width_m / 2
    y0, y1 = vehicle.y_m - vehicle.length_m / 2, vehicle.y_m + vehicle.length_m / 2
    z0, z1 = vehicle.clearance_m, vehicle.height_m
    albedo = np.array(vehicle.albedo_bgr)
    distance = float(np.hypot(vehicle.x_m - camera[0], vehicle.y_m))
    angles = np.linspace(0, 2 * np.pi, WHEEL_SIDES, endpoint=False)
    tyre = _haze_colour(TYRE_ALBEDO * light.sky_bgr, distance, light, spec)

    def wheels(x):
        for axle in (y0 + AXLE_INSET_M, y1 - AXLE_INSET_M):
            circle = np.column_stack([np.full(WHEEL_SIDES, x),
                                      axle + WHEEL_RADIUS_M * np.cos(angles),
                                      WHEEL_RADIUS_M * (1 + np.sin(angles))])
            _fill_polygon(image, spec, circle, tyre)

    near_x = x1 if camera[0] > x1 else x0
    wheels(x0 + x1 - near_x)
    faces = [  # (outward normal, corners)
        ((-1, 0, 0), [(x0, y0, z0), (x0, y1, z0), (x0, y1, z1), (x0, y0, z1)]),
        ((1, 0, 0), [(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)]),
        ((0, -1, 0), [(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)]),
        ((0, 1, 0), [(x0, y1, z0), (x1, y1, z0), (x1, y1, z1), (x0, y1, z1)]),
        ((0, 0, 1), [(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]),
    ]
    for normal, corners in faces:
        normal = np.array(normal, float)
        corners = np.array(corners, float)
        if normal @ (camera - corners.mean(axis=0)) <= 0:
            continue  # faces away from the camera
        # Sky light on a face falls from full (top) to half (vertical).
        colour = albedo * (light.sky_bgr * (1 - HALF_LIT * (1 - normal[2]))
                           + light.sun_bgr * max(normal @ light.sun_direction, 0))
        _fill_polygon(image, spec, corners, _haze_colour(colour, distance, light, spec))
    wheels(near_x)


# === Falling snow and the camera's output ========================================

def falling_snow(image, spec, light, rng):
    """Composite falling flakes over the frame.

    Flakes are impulses splatted into one layer per class, then spread by a slanted
    streak (motion during the exposure) and a blur (defocus): no per-flake drawing.

    Parameters
    ----------
    image : numpy.ndarray
        HxWx3 float32 image, changed in place.
    spec : SceneSpec
        Uses ``snowfall_flakes_per_mpx`` and the image size.
    light : _Light
        Flakes are white snow lit by the sky and sun.
    rng : numpy.random.Generator
        Source of flake positions.
    """
    height, width = image.shape[:2]
    total = rng.poisson(spec.snowfall_flakes_per_mpx * width * height / 1e6)
    flake = (BANK_SNOW_ALBEDO * (light.sky_bgr + HALF_LIT * light.sun_bgr)
             ).astype(np.float32)
    clear = np.ones((height, width), np.float32)   # share of the scene left uncovered
    for share, blur_px, streak_px, alpha in FLAKE_CLASSES:
        count = int(round(total * share))
        layer = np.bincount(rng.integers(0, width * height, count),
                            minlength=width * height).astype(np.float32)
        size = int(streak_px) | 1
        kernel = np.zeros((size, size), np.float32)
        middle = size // 2
        slant = int(round(FLAKE_WIND_SLANT * middle))
        cv2.line(kernel, (middle - slant, 0), (middle + slant, size - 1), 1.0)
        layer = cv2.filter2D(layer.reshape(height, width), -1, kernel / kernel.sum())
        layer = cv2.GaussianBlur(layer, (0, 0), blur_px)
        # Scale so that one flake peaks at its alpha after streak and blur.
        peak = 1 / (2 * math.pi * blur_px ** 2) / max(streak_px, 1)
        clear *= 1 - np.minimum(layer * np.float32(alpha / peak), 1)
    image += (1 - clear)[..., None] * (flake - image)


def camera_output(image, spec, light, rng):
    """Tone curve, sensor noise, 8-bit quantisation and the JPEG round trip.

    Parameters
    ----------
    image : numpy.ndarray
        HxWx3 float32 linear BGR image.
    spec : SceneSpec
        Uses ``sensor_noise_dn`` and ``jpeg_quality``.
    light : _Light
        Its exposure gain raises the noise.
    rng : numpy.random.Generator
        Source of the noise.

    Returns
    -------
    numpy.ndarray
        HxWx3 uint8 BGR image.
    """
    image = cv2.GaussianBlur(image, (0, 0), LENS_BLUR_PX)
    tone = np.power(np.clip(image, 0, 1, out=image), np.float32(1 / DISPLAY_GAMMA),
                    out=image)
    sigma = np.float32(0)
    noise = _NO_BYTES
    if spec.sensor_noise_dn > 0:
        sigma = np.float32(spec.sensor_noise_dn * math.sqrt(max(light.gain, 1)))
        # Random bytes through a table of Gaussian quantiles: ten times faster than
        # drawing normals, and indistinguishable once quantised to 8 bits.
        noise = rng.integers(0, 256, image.shape, dtype=np.uint8)
    frame = np.empty(image.shape, np.uint8)
    _quantise(tone.reshape(-1), noise.reshape(-1), GAUSSIAN_QUANTILES, sigma,
              frame.reshape(-1))
    if spec.jpeg_quality is None:
        return frame
    ok, encoded = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY,
                                               int(spec.jpeg_quality)])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return cv2.imdecode(encoded, cv2.IMREAD_COLOR)


@_jit
def _quantise(tone, noise, quantiles, sigma, out):
    """8-bit pixels of ``255 * tone + sigma * quantiles[noise]``, rounded half to even.

    Empty ``noise``: no sensor noise.
    """
    full = np.float32(255)
    for i in range(tone.size):
        value = full * tone[i]
        if noise.size:
            value += sigma * quantiles[noise[i]]
        out[i] = min(max(np.rint(value), np.float32(0)), full)


@_jit
def _add_haze(image, haze, horizon):
    """``image += haze * (horizon - image)`` in float32 (HxWx3, HxWx1, 3)."""
    for r in range(image.shape[0]):
        for c in range(image.shape[1]):
            for k in range(3):
                image[r, c, k] += haze[r, c, 0] * (horizon[k] - image[r, c, k])


# === Public entry points ==========================================================

def _readonly(array):
    """A float array that cannot be changed."""
    array = np.array(array, float)
    array.setflags(write=False)
    return array


def scene_truth(spec, stretch, light):
    """The truth of a frame: ripples, road geometry, sun.

    Parameters
    ----------
    spec : SceneSpec
        The frame.
    stretch : tuple of float
        Rendered road (start, end) [m].
    light : _Light
        The frame's light.

    Returns
    -------
    SceneTruth
        See :class:`SceneTruth`.
    """
    homography = road_to_image_homography(spec)
    half = spec.road_width_m / 2
    seen = _ground_y_of_corners(spec)
    # All four corners on the ground (a steep camera): the frame ends before the
    # rendered road does, and the points should stay in the frame.
    end = min(stretch[1], seen.max()) if seen.size == 4 else stretch[1]
    length = end - stretch[0]
    near, far = stretch[0] + length / 4, stretch[0] + 3 * length / 4
    road_points = np.array([[-half, near], [half, near], [half, far], [-half, far]])
    image_points = cv2.perspectiveTransform(road_points[None], homography)[0]
    outline = np.array([[-half, stretch[0]], [half, stretch[0]], [half, stretch[1]],
                        [-half, stretch[1]]])
    outline_px = cv2.perspectiveTransform(outline[None], homography)[0]
    w, h = spec.image_width_px - 1, spec.image_height_px - 1
    frame = np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float32)
    _, polygon = cv2.intersectConvexConvex(outline_px.astype(np.float32), frame)
    polygon = np.zeros((0, 2)) if polygon is None else polygon[:, 0]
    ripple_stretch = None
    if spec.ripple_wavelength_m and spec.ripple_contrast > 0:
        start, end = spec.ripple_stretch_m or stretch
        start, end = max(start, stretch[0]), min(end, stretch[1])
        if start < end:
            ripple_stretch = (start, end)
    return SceneTruth(
        ripple_present=ripple_stretch is not None,
        ripple_wavelength_m=spec.ripple_wavelength_m if ripple_stretch else None,
        ripple_stretch_m=ripple_stretch,
        image_points=_readonly(image_points), road_points_m=_readonly(road_points),
        road_to_image=_readonly(homography), road_polygon=_readonly(polygon),
        travel_direction=_readonly([0.0, 1.0]),
        sun_elevation_deg=light.elevation_deg, sun_azimuth_deg=light.azimuth_deg,
        spec=spec)


def camera_view(spec):
    """What a fixed camera sees of the fixed scene, the same in all its frames.

    The pixel rays, the rendered stretch, which pixels show ground, sky or trees,
    their distances, the texel-to-image homography and the mipmap plan depend only
    on :data:`VIEW_FIELDS`; they are cached (:data:`CACHE_SIZE` cameras) and their
    arrays are read-only.

    Parameters
    ----------
    spec : SceneSpec
        Uses :data:`VIEW_FIELDS`.

    Returns
    -------
    _View
        See :class:`_View`.
    """
    return _camera_view(_only(spec, VIEW_FIELDS))


@functools.lru_cache(maxsize=CACHE_SIZE)
def _camera_view(spec):
    """:func:`camera_view` on a spec reduced to :data:`VIEW_FIELDS` (the key)."""
    stretch = rendered_stretch_m(spec)
    rx, ry, rz = pixel_rays(spec)
    down = rz < -HORIZON_EPSILON
    reach = spec.camera_height_m / np.maximum(-rz, HORIZON_EPSILON)
    # Sky and trees are computed only where the near ground does not cover them.
    behind = np.flatnonzero(~down | (reach * ry > stretch[1] + TREELINE_BEYOND_ROAD_M))
    rays = (rx.ravel()[behind], ry.ravel()[behind], rz.ravel()[behind])
    trees, tree_distance, tree_albedo = treeline(spec, rays, stretch)
    sky = ~trees & ~down.ravel()[behind]
    sky_x, sky_y, sky_z = (component[sky] for component in rays)
    norm = np.sqrt(sky_x * sky_x + sky_y * sky_y + sky_z * sky_z)
    zenith_share = np.sqrt(np.clip(sky_z / norm, 0, 1))[:, None]
    ground = down.copy()
    ground.ravel()[behind[trees]] = False
    distance = np.where(ground, reach * np.sqrt(rx * rx + ry * ry + rz * rz), 0)
    distance.ravel()[behind[trees]] = tree_distance[trees]
    shape, to_texel = _texture_frame(spec, stretch)
    texel_to_image = road_to_image_homography(spec) @ np.linalg.inv(to_texel)
    size = (spec.image_width_px, spec.image_height_px)
    return _View(
        stretch=stretch, distance_m=_frozen(distance),
        sky_index=_frozen(behind[sky]),
        sky_rays=_SkyRays(x=_frozen(sky_x), y=_frozen(sky_y), z=_frozen(sky_z),
                          norm=_frozen(norm), zenith_share=_frozen(zenith_share),
                          horizon_share=_frozen(1 - zenith_share)),
        tree_index=_frozen(behind[trees]), tree_albedo=_frozen(tree_albedo[:, None]),
        mip_plan=mip_plan(texel_to_image, ground, size, shape[0]))


@functools.lru_cache(maxsize=CACHE_SIZE)
def _haze_of_view(spec, snowfall_flakes_per_mpx):
    """HxWx1 haze fraction [-] of a :func:`camera_view` key spec, read-only."""
    view = _camera_view(spec)
    haze = haze_fraction(view.distance_m, dataclasses.replace(
        spec, snowfall_flakes_per_mpx=snowfall_flakes_per_mpx))
    return _frozen(haze[..., None])


def render_scene(spec):
    """Render one frame and its truth.

    What a fixed camera sees of the fixed scene (:func:`camera_view`) and its snow
    surface (:func:`snow_surface`) are computed once per camera and reused; the
    light, vehicles, ripples, falling snow and noise are drawn per frame.

    Parameters
    ----------
    spec : SceneSpec
        What to render.

    Returns
    -------
    tuple
        (image, truth): HxWx3 uint8 BGR frame of the spec's size, and
        :class:`SceneTruth`. The same spec gives byte-identical frames.
    """
    view = camera_view(spec)
    stretch = view.stretch
    light = frame_light(spec)
    vehicles = place_vehicles(spec, stretch,
                              np.random.default_rng((spec.seed, STREAM_VEHICLES)))
    texture, _ = road_texture(spec, stretch, light, vehicles)
    image = warp_mipmapped(texture, view.mip_plan,
                           (spec.image_width_px, spec.image_height_px))
    pixels = image.reshape(-1, 3)
    pixels[view.sky_index] = sky_colour(light, view.sky_rays)
    pixels[view.tree_index] = tree_colour(light, view.tree_albedo)
    haze = _haze_of_view(_only(spec, VIEW_FIELDS), spec.snowfall_flakes_per_mpx)
    _add_haze(image, haze, light.horizon_bgr.astype(np.float32))
    if spec.pole_distance_m is not None:
        draw_pole(image, spec, light)
    if spec.fence_post_spacing_m:
        draw_fence(image, spec, light, stretch)
    # Far to near, so nearer vehicles cover farther ones.
    for vehicle in sorted(vehicles, key=lambda v: -v.y_m):
        draw_vehicle(image, spec, light, vehicle)
    if spec.snowfall_flakes_per_mpx > 0:
        falling_snow(image, spec, light,
                     np.random.default_rng((spec.seed, STREAM_FLAKES)))
    frame = camera_output(image, spec, light,
                          np.random.default_rng((spec.seed, STREAM_NOISE)))
    return frame, scene_truth(spec, stretch, light)


def ripple_contrast_at(hour, onset_hour, growth_hours, final_contrast):
    """Ripple contrast of a day whose ripples start growing at ``onset_hour``.

    Parameters
    ----------
    hour : float
        Local time [h].
    onset_hour : float or None
        When the ripples begin [h]; None: they never form.
    growth_hours : float
        Time from onset to full contrast [h].
    final_contrast : float
        Contrast once grown [-], 0 to 1.

    Returns
    -------
    float
        0 before onset, rising smoothly to ``final_contrast`` [-].
    """
    if onset_hour is None:
        return 0.0
    return float(final_contrast * _smoothstep((hour - onset_hour) / growth_hours))


def render_day(spec, hours, onset_hour=None, growth_hours=3.0, final_contrast=0.6):
    """Frames of a fixed camera through a day as ripples form.

    Like the field study's sequence: with ``onset_hour=15`` the road is smooth from
    12:00 to 15:00, ripples are significant by 17:00 and stable by 18:08. The light
    follows each frame's hour; a few vehicles pass at seeded random times; the snow
    surface stays the same (``spec.snow_texture_seed``).

    Parameters
    ----------
    spec : SceneSpec
        The camera, road and weather; its ``ripple_wavelength_m`` is the wavelength
        that grows, its ``hour``, ``ripple_contrast``, ``vehicle_count`` and ``seed``
        are replaced per frame.
    hours : sequence of float
        Local times of the frames [h].
    onset_hour : float or None
        When ripples begin [h]; None: they never form.
    growth_hours : float
        Time from onset to full contrast [h].
    final_contrast : float
        Ripple contrast once grown [-], 0 to 1.

    Returns
    -------
    list of tuple
        (hour, image, truth) per frame, in the order of ``hours``.
    """
    if onset_hour is not None and not spec.ripple_wavelength_m:
        raise ValueError("render_day: ripples need spec.ripple_wavelength_m")
    if growth_hours <= 0:
        raise ValueError("render_day: growth_hours must be positive")
    rng = np.random.default_rng((spec.seed, STREAM_DAY))
    vehicle_counts = rng.poisson(DAY_VEHICLES_PER_FRAME, len(hours))
    frame_seeds = rng.integers(0, 2 ** 31, len(hours))
    frames = []
    for hour, vehicles, seed in zip(hours, vehicle_counts, frame_seeds):
        contrast = ripple_contrast_at(hour, onset_hour, growth_hours, final_contrast)
        frame_spec = dataclasses.replace(spec, hour=float(hour),
                                         ripple_contrast=contrast,
                                         vehicle_count=int(vehicles), seed=int(seed))
        image, truth = render_scene(frame_spec)
        frames.append((float(hour), image, truth))
    return frames
