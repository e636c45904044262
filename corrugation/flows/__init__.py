"""Prefect flows: nightly, backfill, serve. Orchestration only."""
