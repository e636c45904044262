"""One small night of drop-folder inputs, shared by the flow tests and the crash trials.

Weather and traffic that trigger the conditions on 15 Jan 2026 at the shipped toll
gate, and four rendered frames per camera with ripples growing from 15:00.
"""

import dataclasses

SITE = "sapporo-tollgate"
NIGHT = "2026-01-15"
#: The cameras and their heights [m].
CAMERA_HEIGHTS_M = {"gate-north": 6.0, "gate-south": 7.0}
#: Local hours of the night's frames.
FRAME_HOURS = (11.0, 13.0, 15.0, 16.0)


def weather_rows():
    """Hourly weather 12-15 Jan 2026 (JST): 61 cm, 4 cm of snow on the 14th, then
    settling, -1 degC from 10:00 to 16:00 on the 15th, -6 degC otherwise."""
    import pandas as pd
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


def traffic_rows():
    """Hourly counts: 150 vehicles/h from 09:00 to 18:00, 20 at other hours."""
    import pandas as pd
    rows = ["hour_start,vehicles"]
    for start in pd.date_range("2026-01-12 00:00", "2026-01-15 23:00", freq="h"):
        rows.append(f"{start.isoformat()}+09:00,{150 if 9 <= start.hour < 18 else 20}")
    return "\n".join(rows) + "\n"


def write_night_drop(root):
    """Write the night's weather, traffic and frames under ``root`` (a site's drop
    folder) and return each camera's calibration (from the rendered truth)."""
    import cv2

    from corrugation.pipeline.vision import scenes, training
    (root / "weather").mkdir(parents=True)
    (root / "traffic").mkdir()
    (root / "weather" / "weather.csv").write_text(weather_rows())
    (root / "traffic" / "traffic.csv").write_text(traffic_rows())
    calibrations = {}
    for camera, height in CAMERA_HEIGHTS_M.items():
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
    return calibrations
