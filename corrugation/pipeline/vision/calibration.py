"""Camera calibration: from a fixed camera's frame to a top view of the road.

A camera is calibrated by four image points whose positions on the road plane are
known in metres (two painted marks, the corners of a drain cover, cones set out for
the purpose), the road region as a polygon in the image, and the travel direction in
the road plane. The four pairs define the homography from the road plane to the
image (a plane seen by a pinhole camera, Hartley & Zisserman 2004, section 2.3).

:func:`top_view` resamples the road region into a metric top view whose rows run
along the travel direction, so a ripple's wavelength is a fixed number of pixels
anywhere in it. Perspective makes the road's far part coarser in the image than its
near part: a metre of road far away covers few pixels, and ripples there are
smeared below the image's resolution. The top view is therefore limited to the
**resolvable** part of the road, where the frame has at least
``min_image_px_per_wavelength`` pixels per shortest wavelength of the corrugation
band along the road (:func:`along_road_px_per_m` gives that density).

Road coordinates are whatever the four points are given in; the top view turns
them so that the travel direction points down the rows (row 0 the nearest road)
and the across-road axis along the columns.
"""

import dataclasses
import functools
import math
import warnings

import cv2
import numpy as np

from corrugation import errors

#: Top-view samples per shortest wavelength of the band [px]: 5 keeps the band's top
#: frequency at 0.2 cycle/px, well inside Nyquist, with a small top view.
TOP_VIEW_PX_PER_WAVELENGTH = 5.0
#: The frame must have at least this many pixels per shortest wavelength along the
#: road for that part of the road to count as resolvable [px] (above Nyquist's 2,
#: with margin for the lens blur and JPEG loss).
MIN_IMAGE_PX_PER_WAVELENGTH = 3.0
#: Longest stretch of road put in the top view [m]: 20 waves of the longest
#: default wavelength (1.5 m) is plenty for the spectrum; farther road adds nothing.
MAX_TOP_VIEW_LENGTH_M = 30.0
#: Samples along each polygon edge used to find the region's road extent.
EDGE_SAMPLES = 64


@dataclasses.dataclass(frozen=True, eq=False)
class CameraCalibration:
    """How one fixed camera sees its road.

    Parameters
    ----------
    image_points_px : array_like
        4x2 image points (column, row) [px] at the calibration's image size.
    road_points_m : array_like
        4x2 road-plane points [m] of the same four marks, in any planar frame.
    road_polygon_px : array_like
        Nx2 outline (column, row) [px] of the road region to analyse, N >= 3.
    travel_direction : array_like
        2-vector of the travel direction in road coordinates [-]; normalised here.
    image_size_px : tuple of int
        (width, height) [px] of the frames the points were picked on; frames of
        another size of the same aspect (a reduced decode) are scaled to it.
    """

    image_points_px: np.ndarray
    road_points_m: np.ndarray
    road_polygon_px: np.ndarray
    travel_direction: np.ndarray
    image_size_px: tuple

    def __post_init__(self):
        image = np.asarray(self.image_points_px, float)
        road = np.asarray(self.road_points_m, float)
        polygon = np.asarray(self.road_polygon_px, float)
        travel = np.asarray(self.travel_direction, float)
        if image.shape != (4, 2) or road.shape != (4, 2):
            raise ValueError("calibration needs exactly 4 image points and 4 road points,"
                             f" got {image.shape[0] if image.ndim == 2 else image.shape}"
                             f" and {road.shape[0] if road.ndim == 2 else road.shape}")
        if polygon.ndim != 2 or polygon.shape[1] != 2 or len(polygon) < 3:
            raise ValueError("the road polygon needs at least 3 (column, row) points")
        if travel.shape != (2,) or not np.hypot(*travel) > 0:
            raise ValueError("the travel direction must be a non-zero 2-vector")
        width, height = (int(v) for v in self.image_size_px)
        if width <= 0 or height <= 0:
            raise ValueError(f"bad image size {self.image_size_px}")
        if not (np.isfinite(image).all() and np.isfinite(road).all()
                and np.isfinite(polygon).all() and np.isfinite(travel).all()):
            raise ValueError("calibration points must be finite numbers")
        for name, points in (("image", image), ("road", road)):
            if _degenerate(points):
                raise ValueError(f"three of the four {name} points are on one line:"
                                 " pick marks spread over the road")
        object.__setattr__(self, "image_points_px", image)
        object.__setattr__(self, "road_points_m", road)
        object.__setattr__(self, "road_polygon_px", polygon)
        object.__setattr__(self, "travel_direction", travel / np.hypot(*travel))
        object.__setattr__(self, "image_size_px", (width, height))
        # Any 4 pairs fit a homography, but a camera sees all four marks in front of
        # it: the same sign of w at each. Mixed signs mean the image points are not
        # in the order of the road points (the image quadrilateral is the road's
        # folded over the horizon).
        road_aligned = road @ self._rotation().T
        w = (self.road_to_image() @ _homogeneous(road_aligned).T)[2]
        if not np.all(w > 0):
            raise ValueError("the four image points do not match the four road points"
                             " as one camera sees them: give them in the same order")
        # The road_to_image homography is scaled so that the marks have w > 0: so
        # has every point of the road in front of the camera. A polygon vertex with
        # w <= 0 lies on or beyond the horizon (the sky).
        w = (np.linalg.inv(self.road_to_image()) @ _homogeneous(polygon).T)[2]
        if not np.all(w > 0):
            raise ValueError("the road polygon reaches the horizon of the calibration"
                             " or above it: keep it on the road below the horizon")

    def __eq__(self, other):
        if not isinstance(other, CameraCalibration):
            return NotImplemented
        return (self.image_size_px == other.image_size_px
                and all(np.array_equal(getattr(self, name), getattr(other, name))
                        for name in ("image_points_px", "road_points_m",
                                     "road_polygon_px", "travel_direction")))

    def __hash__(self):
        # By value, like __eq__, so per-camera geometry can be cached (top_view).
        return hash((self.image_size_px,) + tuple(
            getattr(self, name).tobytes() for name in
            ("image_points_px", "road_points_m", "road_polygon_px", "travel_direction")))

    def road_to_image(self, image_size_px=None):
        """Homography from road-aligned coordinates [m] to image pixels [px].

        Road-aligned coordinates are (across, along): the road coordinates turned so
        that the travel direction is +along.

        Parameters
        ----------
        image_size_px : tuple of int, optional
            (width, height) of the frame it is applied to; default the calibration's.

        Returns
        -------
        numpy.ndarray
            3x3 homography, scaled so that road points in front of the camera map
            with a positive third (w) coordinate.
        """
        road = self.road_points_m @ self._rotation().T
        # Solved about the marks' centroid, which the camera sees (w > 0 there): with
        # the road origin anywhere, say behind the camera, fixing H[2, 2] = 1 (as
        # getPerspectiveTransform does) would flip the sign of w for the whole road,
        # or be singular for an origin on the camera's principal plane.
        centre = road.mean(axis=0)
        about_centre = cv2.getPerspectiveTransform((road - centre).astype(np.float32),
                                                   self.image_points_px.astype(np.float32))
        shift = np.array([[1.0, 0.0, -centre[0]], [0.0, 1.0, -centre[1]], [0, 0, 1]])
        return self._scale(image_size_px) @ about_centre @ shift

    def polygon_px(self, image_size_px=None):
        """The road polygon [px] on a frame of ``image_size_px`` (default the calibration's)."""
        scale = self._scale(image_size_px)
        return (scale[:2, :2] @ self.road_polygon_px.T).T

    def _rotation(self):
        """Rotation from road coordinates to (across, along), travel along +along."""
        tx, ty = self.travel_direction
        return np.array([[ty, -tx], [tx, ty]])

    def _scale(self, image_size_px):
        if image_size_px is None:
            return np.eye(3)
        width, height = image_size_px
        sx, sy = width / self.image_size_px[0], height / self.image_size_px[1]
        if not math.isclose(sx, sy, rel_tol=0.02):
            raise ValueError(f"frame size {width}x{height} has another aspect than the"
                             f" calibration's {self.image_size_px[0]}x{self.image_size_px[1]}")
        return np.diag([sx, sy, 1.0])


@dataclasses.dataclass(frozen=True, eq=False)
class TopView:
    """A metric top view of the road.

    Parameters
    ----------
    image : numpy.ndarray
        The resampled road (rows along the travel direction, row 0 nearest), float32.
    mask : numpy.ndarray
        Pixels inside the road polygon, the frame and the resolvable part (bool).
    pixel_size_m : float
        Ground size of a pixel [m/px], both axes.
    along_range_m, across_range_m : tuple of float
        Road-aligned extent [m] covered by the rows and the columns.
    top_to_image : numpy.ndarray
        3x3 homography from top-view pixels (column, row) to frame pixels.
    """

    image: np.ndarray
    mask: np.ndarray
    pixel_size_m: float
    along_range_m: tuple
    across_range_m: tuple
    top_to_image: np.ndarray


def along_road_px_per_m(road_to_image, across_m, along_m):
    """Image pixels per metre of travel at road points.

    Parameters
    ----------
    road_to_image : numpy.ndarray
        3x3 homography from road-aligned coordinates (across, along) [m] to pixels.
    across_m, along_m : numpy.ndarray
        Road-aligned coordinates [m] of the points.

    Returns
    -------
    numpy.ndarray
        Length in the image [px] of one metre along the road at each point [px/m]
        (the norm of the homography's derivative along the road); NaN behind the
        camera.
    """
    h = np.asarray(road_to_image, float)
    x, y = np.broadcast_arrays(np.asarray(across_m, float), np.asarray(along_m, float))
    p = np.einsum("ij,j...->i...", h, np.stack([x, y, np.ones_like(x)]))
    du = (h[0, 1] * p[2] - p[0] * h[2, 1]) / p[2] ** 2
    dv = (h[1, 1] * p[2] - p[1] * h[2, 1]) / p[2] ** 2
    return np.where(p[2] > 0, np.hypot(du, dv), np.nan)


def top_view(gray, calibration, *, shortest_wavelength_m=0.2,
             px_per_wavelength=TOP_VIEW_PX_PER_WAVELENGTH,
             min_image_px_per_wavelength=MIN_IMAGE_PX_PER_WAVELENGTH,
             max_length_m=MAX_TOP_VIEW_LENGTH_M):
    """Resample a frame's road region into a metric top view.

    Parameters
    ----------
    gray : numpy.ndarray
        The frame, 2-D grey; any size of the calibration's aspect.
    calibration : CameraCalibration
        The camera's calibration.
    shortest_wavelength_m : float
        Shortest wavelength of the corrugation band [m]; sets the top view's pixel
        size and the resolvable part.
    px_per_wavelength : float
        Top-view pixels per shortest wavelength [px].
    min_image_px_per_wavelength : float
        Frame pixels per shortest wavelength along the road below which the road is
        not resolvable [px].
    max_length_m : float
        Longest stretch of road kept, from the nearest resolvable point [m].

    Returns
    -------
    TopView

    Raises
    ------
    ValueError
        If no part of the road region is resolvable at this frame size.
    """
    height, width = gray.shape[:2]
    plan = _top_view_plan(calibration, (width, height), float(shortest_wavelength_m),
                          float(px_per_wavelength), float(min_image_px_per_wavelength),
                          float(max_length_m))
    flat = gray.astype(np.float32) if gray.dtype != np.float32 else gray
    # Linear interpolation: the top view samples at most as densely as the frame in
    # the resolvable part, so nothing aliases there; farther road is masked out.
    image = cv2.warpPerspective(flat, plan.top_to_image, plan.mask.shape[::-1],
                                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_REPLICATE)
    return dataclasses.replace(plan, image=image)


@functools.lru_cache(maxsize=64)
def _top_view_plan(calibration, size, shortest_wavelength_m, px_per_wavelength,
                   min_image_px_per_wavelength, max_length_m):
    """The geometry of a camera's top view at one frame size (a TopView without image).

    A camera's frames all share it, so it is computed once per camera and size.
    """
    if shortest_wavelength_m <= 0 or px_per_wavelength <= 0:
        raise ValueError("the shortest wavelength and px_per_wavelength must be positive")
    width, height = size
    homography = calibration.road_to_image(size)
    polygon = calibration.polygon_px(size)
    across_range, near, far = road_extent_m(calibration, size, shortest_wavelength_m,
                                            min_image_px_per_wavelength)
    if far <= near:
        raise ValueError(f"no part of the road region has {min_image_px_per_wavelength:g}"
                         f" px per {shortest_wavelength_m:g} m wave along the road in a"
                         f" {width}x{height} frame: decode at a larger size or move the"
                         " region nearer")
    far = min(far, near + max_length_m)
    # The columns cover the region's width over the rows kept only: a polygon that
    # reaches towards the horizon widens without bound in road coordinates.
    corners = _clip_along(_dehomogenise(np.linalg.inv(homography)
                                        @ _homogeneous(polygon).T), far)
    across_range = (float(corners[0].min()), float(corners[0].max()))

    pixel = shortest_wavelength_m / px_per_wavelength
    n_cols = max(1, math.ceil((across_range[1] - across_range[0]) / pixel))
    n_rows = max(1, math.ceil((far - near) / pixel))
    # Integer top-view coordinates are pixel centres (as OpenCV's warps take them),
    # half a pixel in from the region's edges, where the mask below is tested too.
    top_to_road = np.array([[pixel, 0.0, across_range[0] + 0.5 * pixel],
                            [0.0, pixel, near + 0.5 * pixel], [0, 0, 1]])
    top_to_image = homography @ top_to_road

    inside = np.zeros((height, width), np.uint8)
    cv2.fillPoly(inside, [np.round(polygon).astype(np.int32)], 1)
    mask = cv2.warpPerspective(inside, top_to_image, (n_cols, n_rows),
                               flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0
    rows = near + (np.arange(n_rows) + 0.5) * pixel
    cols = across_range[0] + (np.arange(n_cols) + 0.5) * pixel
    density = along_road_px_per_m(homography, cols[None, :], rows[:, None])
    mask &= np.nan_to_num(density) * shortest_wavelength_m >= min_image_px_per_wavelength
    mask.flags.writeable = False
    top_to_image.flags.writeable = False
    return TopView(image=None, mask=mask, pixel_size_m=pixel, along_range_m=(near, far),
                   across_range_m=across_range, top_to_image=top_to_image)


def road_extent_m(calibration, image_size_px, shortest_wavelength_m=0.2,
                  min_image_px_per_wavelength=MIN_IMAGE_PX_PER_WAVELENGTH):
    """Road-aligned extent of the road region, and how far it is resolvable.

    Parameters
    ----------
    calibration : CameraCalibration
        The camera's calibration.
    image_size_px : tuple of int
        (width, height) of the frame analysed [px].
    shortest_wavelength_m : float
        Shortest wavelength of the corrugation band [m].
    min_image_px_per_wavelength : float
        Frame pixels per shortest wavelength below which the road is not resolvable.

    Returns
    -------
    tuple
        ((across_min, across_max), along_near, along_far_resolvable) [m]; the last
        equals ``along_near`` when nothing is resolvable.
    """
    homography = calibration.road_to_image(image_size_px)
    polygon = calibration.polygon_px(image_size_px)
    # The polygon's outline, densely sampled, in road-aligned coordinates.
    closed = np.vstack([polygon, polygon[:1]])
    t = np.linspace(0.0, 1.0, EDGE_SAMPLES, endpoint=False)
    outline = np.vstack([a + t[:, None] * (b - a) for a, b in zip(closed[:-1], closed[1:])])
    road = _dehomogenise(np.linalg.inv(homography) @ _homogeneous(outline).T)
    density = along_road_px_per_m(homography, road[0], road[1])
    near = float(road[1].min())
    resolvable = road[1][np.nan_to_num(density) * shortest_wavelength_m
                         >= min_image_px_per_wavelength]
    far = float(resolvable.max()) if resolvable.size else near
    return (float(road[0].min()), float(road[0].max())), near, far


def _homogeneous(points):
    points = np.asarray(points, float)
    return np.hstack([points, np.ones((len(points), 1))])


def _dehomogenise(p):
    return p[:2] / p[2]


def _clip_along(points, far):
    """Vertices (2xN, across and along) of a road polygon cut to along <= ``far``."""
    kept = []
    for a, b in zip(points.T, np.roll(points, -1, axis=1).T):
        if a[1] <= far:
            kept.append(a)
        if (a[1] - far) * (b[1] - far) < 0:
            kept.append(a + (far - a[1]) / (b[1] - a[1]) * (b - a))
    return np.array(kept).T


def _degenerate(points):
    """Whether three of four 2-D points are (nearly) collinear."""
    scale = max(float(np.ptp(points, axis=0).max()), 1e-12)
    for i in range(4):
        a, b, c = np.delete(points, i, axis=0)
        area = abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
        if area < 1e-6 * scale ** 2:
            return True
    return False


# === Preview ======================================================================

#: Colours (B, G, R) of the preview: the road polygon, the four marks, the part of
#: the road the top view covers, and the top view's grid.
PREVIEW_POLYGON_BGR = (0, 215, 255)
PREVIEW_POINT_BGR = (40, 40, 255)
PREVIEW_EXTENT_BGR = (255, 170, 0)
PREVIEW_GRID_BGR = (80, 220, 80)
#: Brightness kept by top-view pixels outside the mask [-].
PREVIEW_DIM = 0.35
#: Smallest spacing of grid lines in the preview [px]: a 1 m grid denser than this
#: is drawn every 2, 5, 10... m instead.
PREVIEW_MIN_GRID_PX = 12
#: Grid steps tried, finest first [m].
PREVIEW_GRID_STEPS_M = (1, 2, 5, 10, 20, 50, 100)
#: The top-view panel is at most this many times as wide as the frame [-].
PREVIEW_MAX_WIDTH_FACTOR = 2.0


@dataclasses.dataclass(frozen=True)
class MarkedCalibration:
    """A camera calibrated from four marks on one of its frames.

    Attributes
    ----------
    calibration : CameraCalibration
        The calibration.
    view : TopView
        The frame's top view through it.
    preview_bgr : numpy.ndarray
        :func:`calibration_preview` of the frame (BGR).
    """

    calibration: "CameraCalibration"
    view: "TopView"
    preview_bgr: np.ndarray


class NoTopView(ValueError):
    """The marks give no top view of the road (degenerate, or beyond what the frame
    resolves)."""


def calibrate_from_marks(frame_bgr, marks, polygon_px=None, travel_direction=(0.0, 1.0)):
    """Calibrate a camera from four marks on a frame (``corrugation calibrate``).

    Parameters
    ----------
    frame_bgr : numpy.ndarray
        The frame, BGR.
    marks : array_like, shape (4, 4)
        Four marks: image column, row [px] and road x, y [m].
    polygon_px : array_like, shape (n, 2), optional
        The road region to analyse [px] (default: the convex hull of the marks,
        its vertices as given).
    travel_direction : tuple of float, optional
        Travel direction in road coordinates [-].

    Returns
    -------
    MarkedCalibration

    Raises
    ------
    ValueError
        Marks a calibration cannot hold (:class:`CameraCalibration`).
    NoTopView
        Marks that make no top view of the road.

    Warns
    -----
    corrugation.errors.CorrugationWarning
        A mark or polygon vertex outside the frame (the calibration is still made:
        a mark may lie just beyond the picture).
    """
    height, width = frame_bgr.shape[:2]
    points = np.array(marks, float)
    if polygon_px is not None:
        polygon = np.array(polygon_px, float)
    else:
        hull = cv2.convexHull(points[:, :2].astype(np.float32), returnPoints=False)
        polygon = points[hull[:, 0], :2]
    calibration = CameraCalibration(
        image_points_px=points[:, :2], road_points_m=points[:, 2:],
        road_polygon_px=polygon, travel_direction=travel_direction,
        image_size_px=(width, height))
    for name, xy in (("image point", points[:, :2]), ("polygon vertex", polygon)):
        beyond = [i + 1 for i, (u, v) in enumerate(xy)
                  if not (0 <= u <= width - 1 and 0 <= v <= height - 1)]
        if beyond:
            warnings.warn(f"{name} {', '.join(map(str, beyond))} outside the "
                          f"{width}x{height} frame (points are column,row [px])",
                          errors.CorrugationWarning, stacklevel=2)
    try:
        view = top_view(cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2GRAY), calibration)
    except ValueError as exc:
        raise NoTopView(str(exc)) from None
    return MarkedCalibration(calibration, view,
                             calibration_preview(frame_bgr, calibration, view))


def calibration_preview(image_bgr, calibration, view=None):
    """The frame with its calibration drawn, beside the rectified road.

    Left, the frame: the road polygon (yellow), the four marks numbered 1-4 in the
    calibration's order (red) and the part of the road the top view covers (blue).
    Right, the grey top view of :func:`top_view` shown like a map, travel direction
    up (its row 0, the nearest road, at the bottom, as in the frame), pixels outside
    its mask dimmed, scaled to the frame's height, with a grid every metre (every
    2, 5, 10... m when 1 m lines would be too dense) labelled with the distance
    along the road. A caption below states the extent and the pixel size.

    Parameters
    ----------
    image_bgr : numpy.ndarray
        A frame of the camera, HxWx3 BGR or HxW grey, uint8; any size of the
        calibration's aspect.
    calibration : CameraCalibration
        The camera's calibration.
    view : TopView, optional
        The frame's top view, if already computed; default ``top_view`` of the
        frame with its default arguments.

    Returns
    -------
    numpy.ndarray
        HxWx3 uint8 BGR image: the frame and the top view side by side over a
        caption strip.

    Raises
    ------
    ValueError
        If the frame has another aspect than the calibration, or no resolvable road
        (see :func:`top_view`).
    """
    frame = np.asarray(image_bgr)
    if frame.ndim == 2:
        frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    if frame.ndim != 3 or frame.shape[2] != 3:
        raise ValueError(f"expected a BGR or grey frame, got shape {frame.shape}")
    frame = np.clip(frame, 0, 255).astype(np.uint8)  # a copy: drawn on below
    height, width = frame.shape[:2]
    if view is None:
        view = top_view(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY), calibration)
    font = max(0.4, height / 1000)
    thick = max(1, round(height / 400))

    # The frame: polygon, the top view's extent, the numbered marks.
    polygon = calibration.polygon_px((width, height))
    cv2.polylines(frame, [_fixed(polygon)], True, PREVIEW_POLYGON_BGR, thick,
                  cv2.LINE_AA, _SHIFT)
    rows, cols = view.image.shape
    # Integer coordinates are pixel centres: the view's outer edges lie half a pixel out.
    edges = np.array([[0, cols, cols, 0], [0, 0, rows, rows], [1, 1, 1, 1]], float)
    edges[:2] -= 0.5
    corners = view.top_to_image @ edges
    if np.all(corners[2] > 0):  # a box corner off the road could lie behind the camera
        cv2.polylines(frame, [_fixed(_dehomogenise(corners).T)], True,
                      PREVIEW_EXTENT_BGR, thick, cv2.LINE_AA, _SHIFT)
    scale = np.array([width, height]) / calibration.image_size_px
    radius = max(3, round(height / 120))
    for number, point in enumerate(calibration.image_points_px * scale, start=1):
        cv2.circle(frame, tuple(_fixed(point[None])[0]), radius << _SHIFT,
                   PREVIEW_POINT_BGR, thick, cv2.LINE_AA, _SHIFT)
        _label(frame, str(number), point + radius + 2, font, thick, PREVIEW_POINT_BGR)

    # The top view, flipped to travel-up and scaled to the frame's height.
    grey = np.clip(view.image, 0, 255)
    grey = np.where(view.mask, grey, grey * PREVIEW_DIM).astype(np.uint8)[::-1]
    zoom = min(height / rows, PREVIEW_MAX_WIDTH_FACTOR * width / cols)
    size = (max(1, round(cols * zoom)), max(1, round(rows * zoom)))
    shown = cv2.resize(grey, size, interpolation=cv2.INTER_AREA if zoom < 1
                       else cv2.INTER_LINEAR)
    panel = np.zeros((height, size[0], 3), np.uint8)
    top = (height - size[1]) // 2
    panel[top:top + size[1]] = cv2.cvtColor(shown, cv2.COLOR_GRAY2BGR)

    # Grid, in road-aligned metres: top-view sample i of a pixel size p sits at
    # range_start + (i + 0.5) p and is shown at ((i + 0.5) zoom - 0.5) in the
    # resized panel, so a distance d from the range start is at (d / p) zoom - 0.5.
    pixel = view.pixel_size_m
    step = next((s for s in PREVIEW_GRID_STEPS_M if s / pixel * zoom >= PREVIEW_MIN_GRID_PX),
                PREVIEW_GRID_STEPS_M[-1])
    (near, far), (left, right) = view.along_range_m, view.across_range_m
    grid = panel.copy()
    line_height = cv2.getTextSize("0", cv2.FONT_HERSHEY_SIMPLEX, font, thick)[0][1]
    label_every = max(1, math.ceil(3 * line_height / (step / pixel * zoom)))
    labels = []
    for k, along in enumerate(np.arange(math.ceil(near / step) * step, far + 1e-9, step)):
        y = top + (rows - (along - near) / pixel) * zoom - 0.5
        cv2.line(grid, (0, round(y)), (size[0] - 1, round(y)), PREVIEW_GRID_BGR, 1)
        if k % label_every == 0:
            labels.append((f"{along:g} m", y))
    for across in np.arange(math.ceil(left / step) * step, right + 1e-9, step):
        x = (across - left) / pixel * zoom - 0.5
        cv2.line(grid, (round(x), top), (round(x), top + size[1] - 1), PREVIEW_GRID_BGR, 1)
    panel = cv2.addWeighted(grid, 0.6, panel, 0.4, 0)
    for text, y in labels:
        if 1.5 * line_height < y < height - line_height:
            _label(panel, text, (4, y + line_height / 2), font, thick, PREVIEW_GRID_BGR)
    # The travel direction: an arrow up the panel's right side.
    x, length = size[0] - 3 * line_height // 2, 4 * line_height
    for colour, width_px in (((0, 0, 0), thick + 2), ((255, 255, 255), thick)):
        cv2.arrowedLine(panel, (x, top + length + line_height), (x, top + line_height),
                        colour, width_px, cv2.LINE_AA, tipLength=0.3)

    gap = np.full((height, max(2, thick * 2), 3), 64, np.uint8)
    both = np.hstack([frame, gap, panel])
    caption = (f"top view: along {near:.1f} to {far:.1f} m, across {left:.1f} to "
               f"{right:.1f} m, {pixel * 100:.3g} cm/px, travel up; grid {step:g} m; polygon"
               f" yellow, marks red, top view blue")
    text_height = line_height * 2 + 2 * thick
    strip = np.zeros((text_height, both.shape[1], 3), np.uint8)
    fitted = min(font, font * (both.shape[1] - 8)
                 / max(1, cv2.getTextSize(caption, cv2.FONT_HERSHEY_SIMPLEX, font, thick)[0][0]))
    _label(strip, caption, (4, (text_height + line_height) / 2), fitted, thick,
           (255, 255, 255))
    return np.vstack([both, strip])


#: Fractional bits of drawn coordinates (cv2's ``shift``).
_SHIFT = 4


def _fixed(points):
    """Nx2 float points as cv2's fixed-point int32 coordinates."""
    return np.round(np.asarray(points, float) * (1 << _SHIFT)).astype(np.int32)


def _label(image, text, origin, font, thick, colour):
    """Text with a dark outline at ``origin`` (left, baseline) [px]."""
    at = (int(round(origin[0])), int(round(origin[1])))
    cv2.putText(image, text, at, cv2.FONT_HERSHEY_SIMPLEX, font, (0, 0, 0), thick + 2,
                cv2.LINE_AA)
    cv2.putText(image, text, at, cv2.FONT_HERSHEY_SIMPLEX, font, colour, thick, cv2.LINE_AA)
