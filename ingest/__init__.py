"""Ingestion of episode logs and survey responses into the lake's Parquet tables."""
