"""Constants of the HTTP layer."""

API_PREFIX = "/api/v1"
"""Every resource route lives under this prefix (health and metrics routes do not)."""
