"""Site configurations: where a road is, its clock, its station, cameras, thresholds.

A site is one TOML file. The project ships the field study's site under
``corrugation/data/sites/``; sites a user adds live under ``DATA_HOME/sites/`` and
take precedence over a shipped site of the same id. Keys (see the shipped
``sapporo-tollgate.toml``):

``id``, ``name``, ``timezone`` (IANA, e.g. "Asia/Tokyo"), optional ``latitude_deg``
and ``longitude_deg``; ``[station] names`` (how weather sources name the site's
station, used to route multi-station files); ``[[cameras]]`` with ``id`` and
optionally ``[cameras.calibration]`` (below); ``[thresholds]`` (the conditions of
the paper, with units in the key names; a key not among :data:`DEFAULT_THRESHOLDS`
is refused with its name, so a misspelt one cannot be ignored in silence);
optional ``[drop]`` (the night's drop folders, ``weather``, ``traffic`` and a
``[drop.cameras]`` table of camera id = folder; see ``pipeline.night``);
optional ``[columns.weather]`` (canonical
name = source column) and ``[units.weather]`` (canonical name = source unit), which
let the canonical weather reader take the site's own CSV layout (see
``ingest.canonical_weather``).

The road-scale simulation (``pipeline.risk``, docs/MODEL.md "Road mode") reads three
optional tables, each defaulting to documented values:

* ``[fleet.<class>]``: the fleet mix, one table per vehicle class, e.g.
  ``[fleet.car] share = 0.85, frequency_hz = {mean = 1.2, sd = 0.15},
  speed_kmh = {mean = 20.0, sd = 5.0}, mass_kg = 300.0, damping_ratio = 0.3,
  unsprung_mass_kg = 40.0, tyre_stiffness_n_per_m = 180000.0`` (the last two
  optional; default ``model.fleet.DEFAULT_FLEET``: cars, vans, buses);
* ``[snow]``: fields of ``model.road.SnowParameters`` (``force_coefficient_n_per_m``,
  ``deformation_coefficient_n_per_m``, ``critical_speed_kmh``, ``wheel_radius_m``, ``height_limit_factor``...;
  defaults from the lab by similarity; ``corrugation fit-site`` writes them), and
  ``[snow.uncertainty]``: field = [low, high] factors of the ensemble
  (default ``model.ensemble.DEFAULT_UNCERTAINTY``);
* ``[risk]``: :data:`DEFAULT_RISK` (hazard height, ensemble size, passage cap...).

The cameras' ripple days (``vision.timeline``) read ``[ripples]``:
:data:`DEFAULT_RIPPLES` (``wavelength_band_m``, the crest spacings [m] a camera onset
may have).

A camera's calibration (``corrugation calibrate`` writes it; see
``vision.calibration.CameraCalibration``) has five keys, all required; here the
camera of the default synthetic scene (``vision.scenes``)::

    [[cameras]]
    id = "gate-north"

    [cameras.calibration]
    image_size_px = [1280, 960]          # (width, height) of the frames picked on
    image_points_px = [[379.4, 470.9], [899.6, 470.9], [753.1, 296.7], [525.9, 296.7]]
    road_points_m = [[-3.5, 14.4], [3.5, 14.4], [3.5, 34.4], [-3.5, 34.4]]
    road_polygon_px = [[0.0, 921.9], [550.8, 267.1], [728.2, 267.1], [1279.0, 921.9],
                       [1279.0, 959.0], [0.0, 959.0]]
    travel_direction = [0.0, 1.0]        # in road coordinates

``image_points_px`` are the (column, row) [px] of four marks on the road and
``road_points_m`` their road-plane (x, y) [m], in the same order (any planar frame
in metres); ``road_polygon_px`` outlines the road region to analyse (at least three
(column, row) [px], below the horizon); ``travel_direction`` is a road-plane vector.
"""

import dataclasses
import importlib.resources
import pathlib
import re
import tomllib
import zoneinfo

import numpy as np
import tomlkit

from corrugation import errors
from corrugation.display import visible
from corrugation.pipeline import paths
from corrugation.pipeline.vision.calibration import CameraCalibration

#: Thresholds of a new site: the paper's "Field observation" findings.
DEFAULT_THRESHOLDS = {
    "snow_depth_min_cm": 55.0,
    "fresh_snowfall_cm": 4.0,
    "fresh_snowfall_window_days": 3,
    "air_temp_min_c": -2.0,
    "air_temp_max_c": 0.0,
    "traffic_onset_vehicles_per_h": 70.0,
    "traffic_strong_vehicles_per_h": 140.0,
    # The keys below are this project's choices, not the paper's (see
    # pipeline.conditions): how long the conditions must hold together to trigger a
    # day [h], and how far back "declining accumulation" looks for the peak depth [h].
    "min_trigger_hours": 2,
    "snow_decline_window_hours": 24,
}

#: Keys of a ``[fleet.<class>]`` table: distributions ({mean, sd}) and numbers.
FLEET_DISTRIBUTION_KEYS = ("frequency_hz", "speed_kmh")
FLEET_NUMBER_KEYS = ("share", "mass_kg", "damping_ratio")
#: Keys a ``[fleet.<class>]`` table may give (else scaled from the sprung mass).
FLEET_OPTIONAL_NUMBER_KEYS = ("unsprung_mass_kg", "tyre_stiffness_n_per_m")

#: Keys of DEFAULT_THRESHOLDS that are this project's choices rather than the paper's.
PROJECT_THRESHOLD_KEYS = ("min_trigger_hours", "snow_decline_window_hours")

#: Settings of the risk assessment (``pipeline.risk``), overridable in ``[risk]``.
DEFAULT_RISK = {
    # Ripple height (crest to trough) counted as a hazard [m]: about a centimetre of
    # washboard is where drivers feel it and braking suffers (this project's choice).
    "hazard_height_m": 0.01,
    # Ensemble members of a day's prediction, and of each advice variant.
    "ensemble_members": 200,
    "advice_members": 40,
    # Passages simulated per member at most; more are represented by scaling
    # (model.fleet.DEFAULT_MAX_PASSAGES).
    "max_simulated_passages": 1500,
    # ...but never more real passages per simulated one than this [-]
    # (model.fleet.MAX_PASSAGE_SCALE): a busier day simulates more passages.
    "max_passage_scale": 2.0,
    # The periodic stretch simulated [m] and its cells [m].
    # (model.road.RoadParameters: 20 m, 8 mm cells).
    "road_length_m": 20.0,
    "cell_length_m": 0.008,
    # Advice variants: fleet-wide suspension frequency factors [-], speed limits
    # [km/h], and the share of traffic a regulation removes [-].
    "frequency_factors": [0.7, 0.85, 1.15, 1.3],
    "speed_limits_kmh": [10.0, 15.0],
    "traffic_reduction": 0.5,
}

#: Settings of the cameras' ripple days (``vision.timeline``), overridable in
#: ``[ripples]``.
DEFAULT_RIPPLES = {
    # Crest spacings [low, high] a camera onset may have [m]: washboard traffic at
    # 10-40 km/h whose wheels hop at 10-12 Hz leaves crests about 0.75 v / f_hop
    # apart (docs/MODEL.md, road mode; wheel hop after Gillespie 1992, ch. 5), 0.19
    # to 0.83 m; widened to the detector's shortest wave and by a fifth at the top
    # for its wavelength error.
    "wavelength_band_m": [0.2, 1.0],
}

SITE_ID_PATTERN = re.compile(r"[a-z0-9][a-z0-9_-]{0,63}")
#: Longest site name [characters]: the name titles the reports, the season page and
#: the Prefect artifact's description, where a longer one only gets in the way.
SITE_NAME_MAX_CHARS = 200
#: Ids of cameras that ``write_calibration`` adds to a site (they name files too).
CAMERA_ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
#: Keys of a ``[cameras.calibration]`` table.
CALIBRATION_KEYS = ("image_size_px", "image_points_px", "road_points_m",
                    "road_polygon_px", "travel_direction")


@dataclasses.dataclass(frozen=True)
class Site:
    """One site's configuration (see the module docstring for the keys)."""

    id: str
    name: str
    timezone: str
    station_names: tuple = ()
    cameras: tuple = ()
    thresholds: dict = dataclasses.field(default_factory=dict)
    columns: dict = dataclasses.field(default_factory=dict)
    units: dict = dataclasses.field(default_factory=dict)
    path: str = ""
    #: Camera id -> :class:`CameraCalibration`, for the calibrated cameras only.
    calibrations: dict = dataclasses.field(default_factory=dict)
    #: ``[fleet.<class>]`` tables as written (empty: the default fleet).
    fleet: dict = dataclasses.field(default_factory=dict)
    #: ``[snow]`` values as written (empty: the similarity defaults); its
    #: ``uncertainty`` table, if any, under that key.
    snow: dict = dataclasses.field(default_factory=dict)
    #: :data:`DEFAULT_RISK` updated by the file's ``[risk]``.
    risk: dict = dataclasses.field(default_factory=dict)
    #: :data:`DEFAULT_RIPPLES` updated by the file's ``[ripples]``.
    ripples: dict = dataclasses.field(default_factory=lambda: dict(DEFAULT_RIPPLES))
    #: The file's ``[drop]`` table as written (empty: the default drop folders).
    drop: dict = dataclasses.field(default_factory=dict)

    @property
    def zone(self):
        """The site's time zone as a :class:`zoneinfo.ZoneInfo`."""
        return zoneinfo.ZoneInfo(self.timezone)


def validate_timezone(name):
    """Return ``name`` if it is an IANA time zone, else raise ValueError."""
    try:
        zoneinfo.ZoneInfo(name)
    except (zoneinfo.ZoneInfoNotFoundError, ValueError):
        raise ValueError(f"unknown time zone {name!r}: use an IANA name like Asia/Tokyo")
    return name


def load_site(path):
    """Read one site file.

    Parameters
    ----------
    path : str or pathlib.Path
        A TOML site configuration.

    Returns
    -------
    Site

    Raises
    ------
    ValueError
        Naming the file and the problem.
    """
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})")
    return parse_site(text, path)


def parse_site(text, path):
    """:func:`load_site` of the file's text (``path`` names it in the errors and is
    ``Site.path``), so a file can be checked before it is written."""
    path = pathlib.Path(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}")
    for key in ("id", "timezone"):
        if key not in data:
            raise ValueError(f"{path}: missing key {key!r}")
    try:
        validate_timezone(data["timezone"])
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}")
    thresholds = dict(DEFAULT_THRESHOLDS) | _thresholds_table(path, data)
    cameras, calibrations = _cameras(path, data.get("cameras", []))
    fleet, snow, risk = _road_tables(path, data)
    return Site(
        id=data["id"], name=data.get("name", data["id"]), timezone=data["timezone"],
        station_names=tuple(data.get("station", {}).get("names", ())),
        cameras=cameras, thresholds=thresholds, columns=data.get("columns", {}),
        units=data.get("units", {}), path=str(path), calibrations=calibrations,
        fleet=fleet, snow=snow, risk=risk, ripples=_ripples_table(path, data),
        drop=_drop_table(path, data, cameras))


def refuse_unknown_keys(table, known, what, path=None):
    """Refuse the keys of ``table`` not among ``known``, naming them and the keys.

    Parameters
    ----------
    table : dict
        What a file (or a caller) gave.
    known : iterable of str
        The keys there may be.
    what : str
        How one key is called in the message ("threshold", "risk key").
    path : pathlib.Path, optional
        The file, named first in the message.
    """
    unknown = sorted(set(table) - set(known))
    if unknown:
        where = f"{path}: " if path is not None else ""
        raise ValueError(f"{where}unknown {what} {', '.join(unknown)} "
                         f"(keys: {', '.join(known)})")


def _thresholds_table(path, data):
    """The file's ``[thresholds]``: known keys only, each a number."""
    table = data.get("thresholds", {})
    if not isinstance(table, dict):
        raise ValueError(f"{path}: thresholds must be a [thresholds] table")
    refuse_unknown_keys(table, DEFAULT_THRESHOLDS, "threshold", path)
    for key, value in table.items():
        if not _is_number(value):
            raise ValueError(f"{path}: thresholds.{key} must be a number, not {value!r}")
    return table


#: Keys of a ``[drop]`` table: the weather and traffic folders, and the cameras'.
DROP_KEYS = ("weather", "traffic", "cameras")


def _drop_table(path, data, cameras):
    """The file's ``[drop]``: known keys, folders as text, cameras of the site."""
    table = data.get("drop", {})
    if not isinstance(table, dict):
        raise ValueError(f"{path}: drop must be a [drop] table")
    refuse_unknown_keys(table, DROP_KEYS, "drop key", path)
    for key in ("weather", "traffic"):
        if key in table and not isinstance(table[key], str):
            raise ValueError(f"{path}: drop.{key} must be a folder (text)")
    folders = table.get("cameras", {})
    if not isinstance(folders, dict) or not all(isinstance(v, str) for v in folders.values()):
        raise ValueError(f"{path}: drop.cameras must map camera ids to folders")
    strangers = sorted(set(folders) - set(cameras))
    if strangers:
        raise ValueError(f"{path}: drop.cameras names camera {', '.join(strangers)}, not "
                         f"among the site's cameras ({', '.join(cameras) or 'none'})")
    return table


def _ripples_table(path, data):
    """The ``[ripples]`` table over :data:`DEFAULT_RIPPLES`, checked for form."""
    table = data.get("ripples", {})
    if not isinstance(table, dict):
        raise ValueError(f"{path}: ripples must be a [ripples] table")
    refuse_unknown_keys(table, DEFAULT_RIPPLES, "ripples key", path)
    band = table.get("wavelength_band_m", DEFAULT_RIPPLES["wavelength_band_m"])
    if not (isinstance(band, list) and len(band) == 2 and all(map(_is_number, band))
            and 0 < band[0] < band[1]):
        raise ValueError(f"{path}: ripples.wavelength_band_m must be [low, high] in "
                         f"metres with 0 < low < high")
    return dict(DEFAULT_RIPPLES) | table


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _road_tables(path, data):
    """The ``[fleet.*]``, ``[snow]`` and ``[risk]`` tables, checked for shape.

    The values are checked in full where they are used (``model.fleet``,
    ``model.road``); here only what a TOML file can get wrong in form.
    """
    fleet = data.get("fleet", {})
    if not isinstance(fleet, dict) or not all(isinstance(v, dict) for v in fleet.values()):
        raise ValueError(f"{path}: fleet must be [fleet.<class>] tables")
    for name, spec in fleet.items():
        for key in FLEET_DISTRIBUTION_KEYS:
            value = spec.get(key)
            if not (isinstance(value, dict) and _is_number(value.get("mean"))):
                raise ValueError(f"{path}: fleet.{name}.{key} must be {{mean = ..., sd = ...}}")
        for key in FLEET_NUMBER_KEYS:
            if not _is_number(spec.get(key)):
                raise ValueError(f"{path}: fleet.{name}.{key} must be a number")
        for key in FLEET_OPTIONAL_NUMBER_KEYS:
            if key in spec and not _is_number(spec[key]):
                raise ValueError(f"{path}: fleet.{name}.{key} must be a number")
    snow = data.get("snow", {})
    if not isinstance(snow, dict):
        raise ValueError(f"{path}: snow must be a [snow] table")
    for key, value in snow.items():
        if key == "uncertainty":
            if not isinstance(value, dict) or not all(
                    isinstance(v, list) and len(v) == 2 and all(map(_is_number, v))
                    for v in value.values()):
                raise ValueError(f"{path}: snow.uncertainty must map fields to [low, high]")
        elif not _is_number(value):
            raise ValueError(f"{path}: snow.{key} must be a number")
    risk_table = data.get("risk", {})
    refuse_unknown_keys(risk_table, DEFAULT_RISK, "risk key", path)
    return fleet, snow, dict(DEFAULT_RISK) | risk_table


def _cameras(path, entries):
    """Camera ids and calibrations of a site file's ``[[cameras]]`` entries."""
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise ValueError(f"{path}: cameras must be [[cameras]] tables")
    ids, calibrations = [], {}
    for entry in entries:
        camera_id = entry.get("id")
        if not isinstance(camera_id, str) or not camera_id:
            raise ValueError(f"{path}: a [[cameras]] entry has no id")
        if camera_id in ids:
            raise ValueError(f"{path}: camera {camera_id!r} is listed twice")
        ids.append(camera_id)
        if "calibration" in entry:
            calibrations[camera_id] = _parse_calibration(path, camera_id,
                                                         entry["calibration"])
    return tuple(ids), calibrations


def _parse_calibration(path, camera_id, table):
    """A ``[cameras.calibration]`` table as a CameraCalibration, or ValueError."""
    where = f"{path}: camera {camera_id!r}: calibration"
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table ([cameras.calibration])")
    missing = [key for key in CALIBRATION_KEYS if key not in table]
    unknown = sorted(set(table) - set(CALIBRATION_KEYS))
    if missing or unknown:
        problems = ([f"missing {', '.join(missing)}"] if missing else []) + (
            [f"unknown key {', '.join(unknown)}"] if unknown else [])
        raise ValueError(f"{where}: {'; '.join(problems)}"
                         f" (keys: {', '.join(CALIBRATION_KEYS)})")
    size = table["image_size_px"]
    if (not isinstance(size, list) or len(size) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in size)):
        raise ValueError(f"{where}: image_size_px must be [width, height] in whole pixels")
    try:
        return CameraCalibration(
            image_points_px=_numbers(table["image_points_px"]),
            road_points_m=_numbers(table["road_points_m"]),
            road_polygon_px=_numbers(table["road_polygon_px"]),
            travel_direction=_numbers(table["travel_direction"]),
            image_size_px=tuple(size))
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{where}: {exc}") from None


def _numbers(value):
    """A TOML array (of arrays) of numbers as a float array, or ValueError."""
    def check(v):
        if isinstance(v, list):
            for item in v:
                check(item)
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"expected numbers, got {v!r}")
    check(value)
    try:
        return np.asarray(value, float)
    except ValueError:
        raise ValueError("rows of unequal length") from None


def camera_calibration(site, camera_id):
    """The calibration of one of a site's cameras.

    Parameters
    ----------
    site : Site
        The site.
    camera_id : str
        One of ``site.cameras``.

    Returns
    -------
    CameraCalibration

    Raises
    ------
    ValueError
        One line: the camera is unknown (the known ones are listed) or not
        calibrated (with the command that calibrates it).
    """
    if camera_id not in site.cameras:
        known = ", ".join(site.cameras) or "none"
        raise ValueError(f"site {site.id} has no camera {camera_id!r} (cameras: {known})")
    if camera_id not in site.calibrations:
        raise ValueError(f"camera {camera_id!r} of site {site.id} is not calibrated: run"
                         f" corrugation calibrate --site {site.id} --camera {camera_id}"
                         " --image FRAME --points u,v,x,y u,v,x,y u,v,x,y u,v,x,y")
    return site.calibrations[camera_id]


def check_camera(site, camera_id):
    """``camera_id`` when photos of the site may be stored or read under it.

    A site that lists cameras takes only those. A site that lists none (a fresh
    ``sites add``) takes an id that :data:`CAMERA_ID_PATTERN` allows (letters,
    digits, ``.``, ``-`` and ``_``, as ``calibrate`` names a new camera), so no id
    with a control character, a path separator or a space is stored, shown in a
    report or joined into an evidence path.

    Parameters
    ----------
    site : Site
    camera_id : str

    Returns
    -------
    str

    Raises
    ------
    ValueError
        One line naming the site's cameras, or the pattern.
    """
    if site.cameras:
        if camera_id not in site.cameras:
            raise ValueError(f"site {site.id} has no camera {camera_id!r} "
                             f"(cameras: {', '.join(site.cameras)})")
        return camera_id
    if not CAMERA_ID_PATTERN.fullmatch(camera_id):
        raise ValueError(f"camera id {camera_id!r}: site {site.id} lists no cameras, so "
                         f"an id of letters, digits, ., - and _ (at most 64, starting "
                         f"with a letter or digit) is taken")
    return camera_id


def shipped_sites_dir():
    """Folder of the site files shipped with the package."""
    return pathlib.Path(str(importlib.resources.files("corrugation") / "data" / "sites"))


def list_sites(home):
    """Every site, shipped and the user's, by id (the user's win).

    A file that does not load (bad TOML, a missing key, a bad value) is skipped
    with a one-line warning naming it (:class:`corrugation.errors.CorrugationWarning`),
    so one broken file never stops the other sites.

    Parameters
    ----------
    home : pathlib.Path
        The data home.

    Returns
    -------
    dict of str to Site
    """
    sites, _ = _read_sites(home)
    return sites


def _read_sites(home):
    """(sites by id, problem by file) of the shipped and the user's site files.

    A broken user file named for a shipped site (``sapporo-tollgate.toml``, as
    ``calibrate`` writes it) hides that site too: it was meant to replace it, so
    running on the shipped one would run on the wrong cameras and thresholds.
    """
    sites, problems = {}, {}
    for folder in (shipped_sites_dir(), pathlib.Path(home) / "sites"):
        if folder.is_dir():
            for path in sorted(folder.glob("*.toml")):
                try:
                    site = load_site(path)
                except (ValueError, OSError) as exc:
                    problem = str(exc) if str(path) in str(exc) else f"{path}: {exc}"
                    problems[path] = problem
                    sites.pop(path.stem, None)
                    errors.warn(f"site file skipped (the other sites go on): "
                                f"{visible(' '.join(problem.split()))}")
                    continue
                sites[site.id] = site
    return sites, problems


def get_site(home, site_id):
    """The site with this id, or ValueError: why its file does not load, when a
    file named for it is broken, else the known ids."""
    sites, problems = _read_sites(home)
    if site_id not in sites:
        broken = [problem for path, problem in problems.items() if path.stem == site_id]
        if broken:
            raise ValueError(f"site {site_id!r} cannot be read: {broken[-1]}")
        known = ", ".join(sorted(sites)) or "none"
        # The id is echoed raw only when it is one `sites add` would take: a control
        # character must not reach the terminal.
        hint = (f"; create it with: corrugation sites add {site_id} --timezone TZ"
                if SITE_ID_PATTERN.fullmatch(site_id) else "")
        raise ValueError(f"unknown site {site_id!r} (known: {known}){hint}")
    return sites[site_id]


def check_text(what, text, max_chars=None):
    """Refuse text a TOML file cannot hold (lone surrogates, from bytes that are not
    UTF-8 in an argument) or that is longer than ``max_chars``; return it."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise ValueError(f"{what} {visible(text)!r} is not valid Unicode text (bytes "
                         "that are not UTF-8?)") from None
    if max_chars is not None and len(text) > max_chars:
        raise ValueError(f"{what} has {len(text):,} characters; at most {max_chars} "
                         "are allowed")
    return text


def toml_comment(text):
    """``text`` as the body of a one-line TOML comment: control characters (which
    TOML forbids in comments) and line breaks as escapes (:func:`visible`)."""
    return visible(text)


def add_site(home, site_id, timezone, name=None):
    """Create a site file under ``home/sites`` with the default thresholds.

    Parameters
    ----------
    home : pathlib.Path
        The data home.
    site_id : str
        Lower-case letters, digits, ``-`` and ``_``.
    timezone : str
        IANA time zone of the site.
    name : str, optional
        Human name; default the id.

    Returns
    -------
    Site
        As read back from the new file.
    """
    if not SITE_ID_PATTERN.fullmatch(site_id):
        raise ValueError(f"site id {visible(site_id)!r}: use lower-case letters, digits,"
                         " - and _")
    validate_timezone(timezone)
    name = check_text("site name", site_id if name is None else name, SITE_NAME_MAX_CHARS)
    path = pathlib.Path(home) / "sites" / f"{site_id}.toml"
    if site_id in list_sites(home) or path.exists():
        raise ValueError(f"site {site_id!r} exists already ({path})")
    doc = tomlkit.document()
    doc["id"] = site_id
    doc["name"] = name
    doc["timezone"] = timezone
    doc.add(tomlkit.nl())
    station = tomlkit.table()
    station.add(tomlkit.comment("How weather sources name this site's station."))
    station["names"] = tomlkit.array()
    station.add(tomlkit.nl())
    doc["station"] = station
    thresholds = tomlkit.table()
    thresholds.add(tomlkit.comment('Zheng et al., "Field observation".'))
    for key in DEFAULT_THRESHOLDS:
        if key == PROJECT_THRESHOLD_KEYS[0]:
            thresholds.add(tomlkit.comment(
                "This project's choices, not the paper's (see pipeline.conditions)."))
        thresholds[key] = DEFAULT_THRESHOLDS[key]
    doc["thresholds"] = thresholds
    return _replace_site_file(path, doc)


def _calibration_table(calibration):
    """A ``[cameras.calibration]`` tomlkit table, one point per line."""
    def points(array):
        rows = tomlkit.array()
        rows.extend([[float(v) for v in row] for row in array])
        return rows.multiline(True)

    table = tomlkit.table()
    table.add(tomlkit.comment("Written by corrugation calibrate: image (column, row) [px],"
                              " road (x, y) [m]."))
    table["image_size_px"] = [int(v) for v in calibration.image_size_px]
    table["image_points_px"] = points(calibration.image_points_px)
    table["road_points_m"] = points(calibration.road_points_m)
    table["road_polygon_px"] = points(calibration.road_polygon_px)
    table["travel_direction"] = [float(v) for v in calibration.travel_direction]
    table.add(tomlkit.nl())  # a blank line before whatever table follows
    return table


def write_calibration(home, site_id, camera_id, calibration):
    """Write a camera's calibration into its site file, keeping the file's comments.

    A shipped site is not changed: it is copied to ``home/sites/<id>.toml`` first,
    and the copy (which takes precedence) gets the calibration. A camera the site
    does not list yet is added as a new ``[[cameras]]`` entry; an existing
    calibration of the camera is replaced.

    Parameters
    ----------
    home : pathlib.Path
        The data home.
    site_id : str
        The site.
    camera_id : str
        The camera; a new one must match :data:`CAMERA_ID_PATTERN`.
    calibration : CameraCalibration
        What to write.

    Returns
    -------
    Site
        The site as read back from its file.

    Raises
    ------
    ValueError
        Unknown site, bad new camera id, or a site file whose cameras are not
        ``[[cameras]]`` tables.
    """
    path, doc = _user_site_document(home, site_id, "calibrate")
    if "cameras" not in doc:
        doc.append("cameras", tomlkit.aot())
    cameras = doc["cameras"]
    if not isinstance(cameras, tomlkit.items.AoT):
        raise ValueError(f"{path}: cameras must be written as [[cameras]] tables to take"
                         " a calibration")
    entry = next((c for c in cameras if c.get("id") == camera_id), None)
    if entry is None:
        if not CAMERA_ID_PATTERN.fullmatch(camera_id):
            raise ValueError(f"camera id {camera_id!r}: use letters, digits, ., - and _")
        entry = tomlkit.table()
        entry["id"] = camera_id
        cameras.append(entry)
    entry["calibration"] = _calibration_table(calibration)
    return _replace_site_file(path, doc)


def _user_site_document(home, site_id, command):
    """The site's file (a user copy for a shipped site) and its parsed document.

    A shipped site's copy goes to ``home/sites/<id>.toml`` with a header saying so;
    it is written by :func:`_replace_site_file`, never here.
    """
    site = get_site(home, site_id)
    path = pathlib.Path(site.path)
    text = path.read_text(encoding="utf-8")
    if path.resolve().parent == shipped_sites_dir().resolve():
        target = pathlib.Path(home) / "sites" / f"{site.id}.toml"
        if target.exists():  # a user file by that name with another id inside
            raise ValueError(f"{target} exists but is not site {site.id}: rename it to"
                             f" change the shipped site {site.id}")
        text = (f"# Copy of the shipped {path.name}, made by corrugation {command};\n"
                "# this file takes precedence over it.\n" + text)
        path = target
    return path, tomlkit.parse(text)


def _replace_site_file(path, doc):
    """Write ``doc`` to ``path``, whole, only if its text loads as a site.

    The text is made by tomlkit (every string escaped as TOML needs), parsed back
    as a site before anything is written, and then replaces the file atomically
    (:func:`paths.write_atomic`: a temporary file in the same folder, fsynced,
    renamed over the old one), so a crash or a concurrent reader sees the old file
    or the new one, and never a file that does not load.
    """
    text = tomlkit.dumps(doc)
    parse_site(text, path)  # refuse to leave a file that does not load
    path.parent.mkdir(parents=True, exist_ok=True)
    paths.write_atomic(path, text)
    return load_site(path)


def write_thresholds(home, site_id, thresholds, note):
    """Set some of a site's ``[thresholds]``, keeping the file's comments.

    As :func:`write_calibration`, a shipped site is copied to
    ``home/sites/<id>.toml`` first and the copy is changed. Each value written gets
    ``note`` and the value it replaces as its end-of-line comment; keys not given
    keep their values and comments.

    Parameters
    ----------
    home : pathlib.Path
        The data home.
    site_id : str
        The site.
    thresholds : dict
        Keys of :data:`DEFAULT_THRESHOLDS` -> new values (in the key's unit).
    note : str
        Who wrote the values, e.g. "corrugation calibrate-conditions 2026-12-14".

    Returns
    -------
    Site
        The site as read back from its file.

    Raises
    ------
    ValueError
        Unknown site or threshold key.
    """
    refuse_unknown_keys(thresholds, DEFAULT_THRESHOLDS, "threshold")
    return _write_noted_values(home, site_id, "calibrate-conditions", "thresholds",
                               thresholds, get_site(home, site_id).thresholds, note)


def write_snow(home, site_id, values, note):
    """Set some of a site's ``[snow]`` values, keeping the file's comments.

    As :func:`write_thresholds`: a shipped site is copied to ``home/sites`` first;
    each value gets ``note`` (and the value it replaces, if any) as its comment.

    Parameters
    ----------
    home : pathlib.Path
        The data home.
    site_id : str
        The site.
    values : dict
        Fields of ``model.road.SnowParameters`` -> numbers (in the field's unit).
    note : str
        Who wrote them, e.g. "corrugation fit-site 2016-01-19..2016-01-20".

    Returns
    -------
    Site
        As read back from its file.
    """
    return _write_noted_values(home, site_id, "fit-site", "snow",
                               {k: float(v) for k, v in values.items()},
                               get_site(home, site_id).snow, note)


def _write_noted_values(home, site_id, command, table_name, values, current, note):
    """Set ``values`` in the site file's ``[table_name]``, each commented with
    ``note`` and the value it replaces (from ``current``, when it had one)."""
    path, doc = _user_site_document(home, site_id, command)
    if table_name not in doc:
        doc.append(table_name, tomlkit.table())
    table = doc[table_name]
    for key, value in values.items():
        item = tomlkit.item(value)
        was = f"; was {tomlkit.item(current[key]).as_string()}" if key in current else ""
        item.comment(toml_comment(f"{note}{was}"))
        table[key] = item
    return _replace_site_file(path, doc)
