-- ripple days: onset status (onset, doubtful, none) and the model used
ALTER TABLE ripple_day_results ADD COLUMN onset_status VARCHAR;
ALTER TABLE ripple_day_results ADD COLUMN candidate_onset_at TIMESTAMPTZ;
ALTER TABLE ripple_day_results ADD COLUMN onset_note VARCHAR;
ALTER TABLE ripple_day_results ADD COLUMN sustain_min DOUBLE;
ALTER TABLE ripple_day_results ADD COLUMN wavelength_band_low_m DOUBLE;
ALTER TABLE ripple_day_results ADD COLUMN wavelength_band_high_m DOUBLE;
ALTER TABLE ripple_day_results ADD COLUMN model_file VARCHAR;
UPDATE ripple_day_results
SET onset_status = CASE WHEN onset_at IS NULL THEN 'none' ELSE 'onset' END,
    candidate_onset_at = onset_at;
CREATE OR REPLACE VIEW ripple_days AS
SELECT site_id, camera_id, local_date, frames, frames_ok, frames_present, onset_at,
       present_from_start, growth_stop_at, peak_at, max_score, wavelength_m,
       wavelength_px, calibrated, evidence_paths, timezone, smooth_window_min,
       presence_threshold, sustain_frames, growth_fraction, model_version, analysed_at,
       onset_status, candidate_onset_at, onset_note, sustain_min, wavelength_band_low_m,
       wavelength_band_high_m, model_file
FROM ripple_day_results;
