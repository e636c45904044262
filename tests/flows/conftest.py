"""Fixtures of the flow tests: one Prefect test server for the session, a small night."""

import dataclasses
import os
import pathlib
import shutil
import tempfile

# Prefect reads its settings at import: before any test module imports it.
os.environ.setdefault("PREFECT_HOME", tempfile.mkdtemp(prefix="corrugation-prefect-"))
os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")

import cv2  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

SITE = "sapporo-tollgate"
NIGHT = "2026-01-15"
#: Local hours of the night's frames.
FRAME_HOURS = (11.0, 13.0, 15.0, 16.0)


@pytest.fixture(scope="session")
def prefect_server():
    """One temporary Prefect server for every flow test."""
    from prefect.testing.utilities import prefect_test_harness
    with prefect_test_harness(server_startup_timeout=120):
        yield


def _weather_rows():
    """Hourly weather 12-15 Jan 2026 (JST): 61 cm, 4 cm of snow on the 14th, then
    settling, -1 degC from 10:00 to 16:00 on the 15th, -6 degC otherwise."""
    rows = ["observed_at,air_temp_c,snow_depth_cm,snowfall_cm,station"]
    for end in pd.date_range("2026-01-12 01:00", "2026-01-16 00:00", freq="h"):
        local = end - pd.Timedelta(hours=1)
        fresh = local.day == 14 and local.hour < 4
        settled = 1 if local.day == 15 and local.hour >= 12 else 0
        depth = 61 + (4 if local.day >= 14 and not (local.day == 14 and local.hour < 4)
                      else 0) - settled
        temp = -1.0 if local.day == 15 and 10 <= local.hour <= 16 else -6.0
        rows.append(f"{end.isoformat()}+09:00,{temp},{depth},{1 if fresh else 0},Sapporo")
    return "\n".join(rows) + "\n"


def _traffic_rows():
    """Hourly counts: 150 vehicles/h from 09:00 to 18:00, 20 at other hours."""
    rows = ["hour_start,vehicles"]
    for start in pd.date_range("2026-01-12 00:00", "2026-01-15 23:00", freq="h"):
        rows.append(f"{start.isoformat()}+09:00,{150 if 9 <= start.hour < 18 else 20}")
    return "\n".join(rows) + "\n"


@pytest.fixture(scope="session")
def night_drop(tmp_path_factory):
    """Drop folders of one night: weather, traffic, and 4 frames of each camera with
    ripples growing from 15:00; plus the cameras' calibrations."""
    from corrugation.pipeline.vision import scenes, training
    root = tmp_path_factory.mktemp("drop") / SITE
    (root / "weather").mkdir(parents=True)
    (root / "traffic").mkdir()
    (root / "weather" / "weather.csv").write_text(_weather_rows())
    (root / "traffic" / "traffic.csv").write_text(_traffic_rows())
    calibrations = {}
    for camera, height in (("gate-north", 6.0), ("gate-south", 7.0)):
        folder = root / "cameras" / camera / NIGHT
        folder.mkdir(parents=True)
        base = scenes.SceneSpec(ripple_wavelength_m=0.5, camera_height_m=height)
        for hour in FRAME_HOURS:
            contrast = scenes.ripple_contrast_at(hour, 15.0, 1.0, 0.6)
            image, truth = scenes.render_scene(dataclasses.replace(
                base, hour=hour, ripple_contrast=contrast, seed=int(hour)))
            cv2.imwrite(str(folder / f"{camera}_{NIGHT.replace('-', '')}_"
                                     f"{int(hour):02d}0000.jpg"), image)
        calibrations[camera] = training.truth_calibration(truth)
    return root, calibrations


@pytest.fixture
def night_home(tmp_path, night_drop):
    """A data home holding a copy of the night's drop folders and calibrated cameras."""
    from corrugation.pipeline import sites
    root, calibrations = night_drop
    home = tmp_path / "home"
    shutil.copytree(root, home / "drop" / SITE)
    for camera, calibration in calibrations.items():
        sites.write_calibration(home, SITE, camera, calibration)
    return home


def table_checksums(db_path):
    """Every base table's rows, sorted, as text: equal iff the content is equal."""
    import duckdb
    con = duckdb.connect(str(db_path), read_only=True)
    try:
        con.execute("SET TimeZone = 'UTC'")
        names = [row[0] for row in con.execute(
            "SELECT table_name FROM information_schema.tables WHERE table_type = "
            "'BASE TABLE' ORDER BY table_name").fetchall()]
        return {name: repr(con.execute(f"SELECT * FROM {name} ORDER BY ALL").fetchall())
                for name in names}
    finally:
        con.close()


@pytest.fixture
def checksums():
    """:func:`table_checksums`."""
    return table_checksums


def _files_under(folder):
    """Relative path -> bytes of every file under ``folder``."""
    folder = pathlib.Path(folder)
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def files_under():
    """Relative path -> bytes of every file under a folder."""
    return _files_under
