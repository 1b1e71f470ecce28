"""Campaigns: many independent cases on one engine (serial or dask.distributed), see docs/campaigns.md."""
