"""The SCAMP control station."""
