-- risk assessment: per-site daily simulated ripples, risk level and advice
CREATE TABLE risk_results (
    site_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    triggered BOOLEAN NOT NULL,
    severity VARCHAR NOT NULL,
    risk_level VARCHAR NOT NULL,
    predicted_height_m DOUBLE,
    predicted_wavelength_m DOUBLE,
    height_low_m DOUBLE,
    height_high_m DOUBLE,
    wavelength_low_m DOUBLE,
    wavelength_high_m DOUBLE,
    hazard_height_m DOUBLE NOT NULL,
    passages_to_hazard INTEGER,
    probability_hazard DOUBLE,
    vehicles DOUBLE NOT NULL,
    passages INTEGER NOT NULL,
    passage_scale DOUBLE NOT NULL,
    ensemble_members INTEGER NOT NULL,
    qualifying_hours INTEGER NOT NULL,
    camera_evidence VARCHAR NOT NULL,
    observed_wavelength_m DOUBLE,
    explanation VARCHAR NOT NULL,
    advice_json VARCHAR NOT NULL,
    growth_json VARCHAR NOT NULL,
    caveats VARCHAR[] NOT NULL,
    snow_json VARCHAR NOT NULL,
    model_version VARCHAR NOT NULL
);
CREATE VIEW risk_daily AS
SELECT site_id, local_date, triggered, severity, risk_level, predicted_height_m,
       predicted_wavelength_m, height_low_m, height_high_m, wavelength_low_m,
       wavelength_high_m, hazard_height_m, passages_to_hazard, probability_hazard,
       vehicles, passages, passage_scale, ensemble_members, qualifying_hours,
       camera_evidence, observed_wavelength_m, explanation, advice_json, growth_json,
       caveats, snow_json, model_version
FROM risk_results;
