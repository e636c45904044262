-- frame labels: every mark an operator made, and the current label per frame
CREATE TABLE frame_label_marks (
    mark BIGINT NOT NULL,
    site_id VARCHAR NOT NULL,
    camera_id VARCHAR NOT NULL,
    sha256 VARCHAR NOT NULL,
    path VARCHAR NOT NULL,
    label VARCHAR NOT NULL,
    wavelength_m DOUBLE,
    labelled_at TIMESTAMPTZ NOT NULL,
    labeller VARCHAR NOT NULL
);
CREATE VIEW frame_labels AS
SELECT site_id, camera_id, path, sha256, label, wavelength_m, labelled_at, labeller
FROM (SELECT *, row_number() OVER (PARTITION BY site_id, camera_id, sha256
                                   ORDER BY mark DESC) AS pick
      FROM frame_label_marks)
WHERE pick = 1;
