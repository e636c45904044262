-- observation tables, run log and the users' views
CREATE TABLE ingest_runs (
    ingest_run_id VARCHAR PRIMARY KEY,
    started_at TIMESTAMPTZ NOT NULL,
    kind VARCHAR NOT NULL,
    source_path VARCHAR NOT NULL,
    format VARCHAR NOT NULL,
    site_id VARCHAR,
    source_sha256 VARCHAR NOT NULL,
    accepted INTEGER NOT NULL,
    flagged INTEGER NOT NULL,
    rejected INTEGER NOT NULL
);
CREATE TABLE rejected_inputs (
    ingest_run_id VARCHAR NOT NULL,
    source_path VARCHAR NOT NULL,
    line INTEGER,
    reason VARCHAR NOT NULL
);
CREATE TABLE weather_hourly_obs (
    site_id VARCHAR NOT NULL,
    source VARCHAR NOT NULL,
    observed_at TIMESTAMPTZ NOT NULL,
    local_date DATE NOT NULL,
    air_temp_c DOUBLE,
    snow_depth_cm DOUBLE,
    snowfall_cm DOUBLE,
    qc_flags VARCHAR[] NOT NULL,
    ingest_run_id VARCHAR NOT NULL
);
CREATE TABLE weather_daily_obs (
    site_id VARCHAR NOT NULL,
    source VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    air_temp_mean_c DOUBLE,
    air_temp_min_c DOUBLE,
    air_temp_max_c DOUBLE,
    snow_depth_cm DOUBLE,
    snowfall_cm DOUBLE,
    qc_flags VARCHAR[] NOT NULL,
    ingest_run_id VARCHAR NOT NULL
);
CREATE TABLE traffic_hourly_obs (
    site_id VARCHAR NOT NULL,
    source VARCHAR NOT NULL,
    hour_start TIMESTAMPTZ NOT NULL,
    vehicles DOUBLE,
    qc_flags VARCHAR[] NOT NULL,
    ingest_run_id VARCHAR NOT NULL
);
CREATE TABLE photo_frames (
    site_id VARCHAR NOT NULL,
    camera_id VARCHAR NOT NULL,
    sha256 VARCHAR NOT NULL,
    captured_at TIMESTAMPTZ NOT NULL,
    path VARCHAR NOT NULL,
    bytes BIGINT NOT NULL,
    time_source VARCHAR NOT NULL,
    status VARCHAR NOT NULL,
    qc_flags VARCHAR[] NOT NULL,
    ingest_run_id VARCHAR NOT NULL
);
-- A value is flagged for an element when a flag names that element ("range:air_temp_c")
-- or names no element at all ("duplicate_conflict" applies to the whole row).
CREATE MACRO qc_flagged(flags, element) AS
    len(list_filter(flags, lambda f: NOT contains(f, ':') OR ends_with(f, ':' || element))) > 0;
CREATE VIEW weather_hourly AS
SELECT site_id, observed_at, local_date, air_temp_c, snow_depth_cm, snowfall_cm,
       source, qc_flags
FROM (SELECT *, row_number() OVER (PARTITION BY site_id, observed_at
                                   ORDER BY len(qc_flags), source) AS pick
      FROM weather_hourly_obs)
WHERE pick = 1;
CREATE VIEW weather_daily AS
SELECT site_id, local_date, air_temp_mean_c, air_temp_min_c, air_temp_max_c,
       snow_depth_cm, snowfall_cm, source, qc_flags, 'daily' AS origin,
       CAST(NULL AS INTEGER) AS hours
FROM weather_daily_obs
UNION ALL
SELECT site_id, local_date,
       avg(air_temp_c) FILTER (WHERE NOT qc_flagged(qc_flags, 'air_temp_c')),
       min(air_temp_c) FILTER (WHERE NOT qc_flagged(qc_flags, 'air_temp_c')),
       max(air_temp_c) FILTER (WHERE NOT qc_flagged(qc_flags, 'air_temp_c')),
       max(snow_depth_cm) FILTER (WHERE NOT qc_flagged(qc_flags, 'snow_depth_cm')),
       sum(snowfall_cm) FILTER (WHERE NOT qc_flagged(qc_flags, 'snowfall_cm')),
       source || ' (hourly)',
       list_filter([
           CASE WHEN count(*) < 24 THEN 'incomplete_day:' || count(*) || 'h' END,
           CASE WHEN count(*) FILTER (WHERE len(qc_flags) > 0) > 0
                THEN 'ignored_flagged_hours:'
                     || count(*) FILTER (WHERE len(qc_flags) > 0) END
       ], lambda f: f IS NOT NULL),
       'hourly', CAST(count(*) AS INTEGER)
FROM weather_hourly_obs
GROUP BY site_id, source, local_date;
CREATE VIEW traffic_hourly AS
SELECT site_id, hour_start, vehicles, source, qc_flags
FROM (SELECT *, row_number() OVER (PARTITION BY site_id, hour_start
                                   ORDER BY len(qc_flags), source) AS pick
      FROM traffic_hourly_obs)
WHERE pick = 1;
CREATE VIEW photos AS
SELECT site_id, camera_id, captured_at, path, sha256, status, bytes, time_source
FROM photo_frames;
