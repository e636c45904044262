-- conditions engine: per-site daily results and their view
CREATE TABLE conditions_results (
    site_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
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
    thresholds VARCHAR NOT NULL
);
CREATE VIEW daily_conditions AS
SELECT site_id, local_date, mode, snow, temperature, traffic, triggered, severity,
       hours, explanation, snow_detail, temperature_detail, traffic_detail,
       qualifying_hours, caveats, thresholds
FROM conditions_results;
