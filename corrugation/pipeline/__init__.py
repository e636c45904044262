"""The field-observation side: ingest, QC, store, vision, conditions, risk, reports."""
