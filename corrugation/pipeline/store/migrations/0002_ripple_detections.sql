-- ripple detections: per-frame results, day summaries and their views
CREATE TABLE ripple_frame_results (
    site_id VARCHAR NOT NULL,
    camera_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    captured_at TIMESTAMPTZ NOT NULL,
    path VARCHAR NOT NULL,
    sha256 VARCHAR NOT NULL,
    frame_ok BOOLEAN NOT NULL,
    reason VARCHAR,
    ripple_present BOOLEAN,
    ripple_score DOUBLE,
    score_smooth DOUBLE,
    wavelength_m DOUBLE,
    wavelength_px DOUBLE,
    wavelength_smooth_m DOUBLE,
    wavelength_smooth_px DOUBLE,
    contrast_smooth DOUBLE,
    calibrated BOOLEAN NOT NULL,
    peak_to_background DOUBLE,
    autocorrelation DOUBLE,
    orientation_ratio DOUBLE,
    cross_periodicity DOUBLE,
    harmonicity DOUBLE,
    band_energy DOUBLE,
    strip_agreement DOUBLE,
    ripple_contrast DOUBLE,
    ripple_count DOUBLE,
    wave_angle_deg DOUBLE,
    model_version VARCHAR NOT NULL,
    analysed_at TIMESTAMPTZ NOT NULL
);
CREATE TABLE ripple_day_results (
    site_id VARCHAR NOT NULL,
    camera_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    timezone VARCHAR NOT NULL,
    frames INTEGER NOT NULL,
    frames_ok INTEGER NOT NULL,
    frames_present INTEGER NOT NULL,
    onset_at TIMESTAMPTZ,
    present_from_start BOOLEAN NOT NULL,
    growth_stop_at TIMESTAMPTZ,
    peak_at TIMESTAMPTZ,
    max_score DOUBLE,
    wavelength_m DOUBLE,
    wavelength_px DOUBLE,
    calibrated BOOLEAN NOT NULL,
    evidence_paths VARCHAR[] NOT NULL,
    smooth_window_min DOUBLE NOT NULL,
    presence_threshold DOUBLE NOT NULL,
    sustain_frames INTEGER NOT NULL,
    growth_fraction DOUBLE NOT NULL,
    model_version VARCHAR NOT NULL,
    analysed_at TIMESTAMPTZ NOT NULL
);
CREATE VIEW ripple_timeline AS
SELECT site_id, camera_id, local_date, captured_at, frame_ok, reason, ripple_present,
       ripple_score, score_smooth, wavelength_m, wavelength_smooth_m, wavelength_px,
       wavelength_smooth_px, calibrated, peak_to_background, autocorrelation,
       orientation_ratio, cross_periodicity, harmonicity, band_energy, strip_agreement,
       ripple_contrast, contrast_smooth, ripple_count, wave_angle_deg, path, sha256, model_version, analysed_at
FROM ripple_frame_results;
CREATE VIEW ripple_days AS
SELECT site_id, camera_id, local_date, frames, frames_ok, frames_present, onset_at,
       present_from_start, growth_stop_at, peak_at, max_score, wavelength_m,
       wavelength_px, calibrated, evidence_paths, timezone, smooth_window_min,
       presence_threshold, sustain_frames, growth_fraction, model_version, analysed_at
FROM ripple_day_results;
