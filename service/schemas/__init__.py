"""Pydantic request and response bodies, one module per resource.

ORM models live apart, in ``service.db.models``.
"""
