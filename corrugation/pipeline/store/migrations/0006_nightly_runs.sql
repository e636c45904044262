-- nightly run log: per site and date, complete or what was missing
CREATE TABLE nightly_run_results (
    site_id VARCHAR NOT NULL,
    local_date DATE NOT NULL,
    complete BOOLEAN NOT NULL,
    missing VARCHAR[] NOT NULL,
    triggered BOOLEAN,
    risk_level VARCHAR,
    report_path VARCHAR
);
CREATE VIEW nightly_runs AS
SELECT site_id, local_date, complete, missing, triggered, risk_level, report_path
FROM nightly_run_results;
