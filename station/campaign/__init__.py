"""Campaigns: thousands of tank-test sessions on Dask, with the answers as tables and plots."""
