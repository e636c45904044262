-- weather forecasts and the conditions outlook run on them
CREATE TABLE weather_forecast_hourly_obs (
    site_id VARCHAR NOT NULL,
    source VARCHAR NOT NULL,
    issued_at TIMESTAMPTZ NOT NULL,
    observed_at TIMESTAMPTZ NOT NULL,
    local_date DATE NOT NULL,
    air_temp_c DOUBLE,
    snow_depth_cm DOUBLE,
    snowfall_cm DOUBLE,
    qc_flags VARCHAR[] NOT NULL,
    ingest_run_id VARCHAR NOT NULL
);
CREATE VIEW weather_forecast_hourly AS
SELECT site_id, issued_at, observed_at, local_date, air_temp_c, snow_depth_cm,
       snowfall_cm, source, qc_flags
FROM (SELECT *, row_number() OVER (PARTITION BY site_id, issued_at, observed_at
                                   ORDER BY len(qc_flags), source) AS pick
      FROM weather_forecast_hourly_obs)
WHERE pick = 1;
CREATE TABLE conditions_outlook_results (
    site_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    issued_at TIMESTAMPTZ NOT NULL,
    mode VARCHAR NOT NULL,
    snow VARCHAR NOT NULL,
    snow_detail VARCHAR NOT NULL,
    temperature VARCHAR NOT NULL,
    temperature_detail VARCHAR NOT NULL,
    traffic VARCHAR NOT NULL,
    traffic_detail VARCHAR NOT NULL,
    triggered BOOLEAN NOT NULL,
    severity VARCHAR NOT NULL,
    hours INTEGER,
    qualifying_hours TIMESTAMPTZ[] NOT NULL,
    caveats VARCHAR[] NOT NULL,
    explanation VARCHAR NOT NULL,
    thresholds VARCHAR NOT NULL,
    forecast_hours INTEGER NOT NULL,
    observed_hours INTEGER NOT NULL
);
CREATE VIEW conditions_outlook AS
SELECT site_id, local_date, issued_at, 'forecast' AS source, mode, snow, temperature,
       traffic, triggered, severity, hours, explanation, snow_detail,
       temperature_detail, traffic_detail, qualifying_hours, caveats, thresholds,
       forecast_hours, observed_hours
FROM conditions_outlook_results;
