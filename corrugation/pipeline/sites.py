"""Site configurations: where a road is, its clock, its station, cameras, thresholds.

A site is one TOML file. The project ships the field study's site under
``corrugation/data/sites/``; sites a user adds live under ``DATA_HOME/sites/`` and
take precedence over a shipped site of the same id. Keys (see the shipped
``sapporo-tollgate.toml``):

``id``, ``name``, ``timezone`` (IANA, e.g. "Asia/Tokyo"), optional ``latitude_deg``
and ``longitude_deg``; ``[station] names`` (how weather sources name the site's
station, used to route multi-station files); ``[[cameras]]`` with ``id``;
``[thresholds]`` (the conditions of the paper, with units in the key names); optional
``[columns.weather]`` (canonical name = source column) and ``[units.weather]``
(canonical name = source unit), which let the canonical weather reader take the
site's own CSV layout (see ``ingest.canonical_weather``).
"""

import dataclasses
import importlib.resources
import pathlib
import re
import tomllib
import zoneinfo

#: Thresholds of a new site: the paper's "Field observation" findings.
DEFAULT_THRESHOLDS = {
    "snow_depth_min_cm": 55.0,
    "fresh_snowfall_cm": 4.0,
    "fresh_snowfall_window_days": 3,
    "air_temp_min_c": -2.0,
    "air_temp_max_c": 0.0,
    "traffic_onset_vehicles_per_h": 70.0,
    "traffic_strong_vehicles_per_h": 140.0,
}

SITE_ID_PATTERN = re.compile(r"[a-z0-9][a-z0-9_-]{0,63}")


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
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}")
    for key in ("id", "timezone"):
        if key not in data:
            raise ValueError(f"{path}: missing key {key!r}")
    try:
        validate_timezone(data["timezone"])
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}")
    thresholds = dict(DEFAULT_THRESHOLDS) | data.get("thresholds", {})
    return Site(
        id=data["id"], name=data.get("name", data["id"]), timezone=data["timezone"],
        station_names=tuple(data.get("station", {}).get("names", ())),
        cameras=tuple(c["id"] for c in data.get("cameras", ())),
        thresholds=thresholds, columns=data.get("columns", {}),
        units=data.get("units", {}), path=str(path))


def shipped_sites_dir():
    """Folder of the site files shipped with the package."""
    return pathlib.Path(str(importlib.resources.files("corrugation") / "data" / "sites"))


def list_sites(home):
    """Every site, shipped and the user's, by id (the user's win).

    Parameters
    ----------
    home : pathlib.Path
        The data home.

    Returns
    -------
    dict of str to Site
    """
    sites = {}
    for folder in (shipped_sites_dir(), pathlib.Path(home) / "sites"):
        if folder.is_dir():
            for path in sorted(folder.glob("*.toml")):
                site = load_site(path)
                sites[site.id] = site
    return sites


def get_site(home, site_id):
    """The site with this id, or ValueError listing the known ones."""
    sites = list_sites(home)
    if site_id not in sites:
        known = ", ".join(sorted(sites)) or "none"
        raise ValueError(f"unknown site {site_id!r} (known: {known}); "
                         f"create it with: corrugation sites add {site_id} --timezone TZ")
    return sites[site_id]


def _toml_value(value):
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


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
        raise ValueError(f"site id {site_id!r}: use lower-case letters, digits, - and _")
    validate_timezone(timezone)
    if site_id in list_sites(home):
        raise ValueError(f"site {site_id!r} exists already")
    folder = pathlib.Path(home) / "sites"
    folder.mkdir(parents=True, exist_ok=True)
    lines = [f"id = {_toml_value(site_id)}", f"name = {_toml_value(name or site_id)}",
             f"timezone = {_toml_value(timezone)}", "", "[station]",
             "# How weather sources name this site's station.", "names = []", "",
             "[thresholds]", "# Zheng et al., \"Field observation\"."]
    lines += [f"{key} = {_toml_value(value)}" for key, value in DEFAULT_THRESHOLDS.items()]
    path = folder / f"{site_id}.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return load_site(path)
