-- per-site detector models: the registry of trained presence models
CREATE TABLE detector_model_results (
    site_id VARCHAR NOT NULL,
    camera_id VARCHAR,
    version INTEGER NOT NULL,
    model_version VARCHAR NOT NULL,
    created_at TIMESTAMPTZ NOT NULL,
    labelled_frames INTEGER NOT NULL,
    cv_roc_auc DOUBLE,
    default_roc_auc DOUBLE,
    metrics VARCHAR NOT NULL,
    training_data_sha256 VARCHAR NOT NULL,
    file VARCHAR NOT NULL
);
CREATE VIEW detector_models AS
SELECT site_id, camera_id, version, model_version, created_at, labelled_frames,
       cv_roc_auc, default_roc_auc, metrics, training_data_sha256, file
FROM detector_model_results;
