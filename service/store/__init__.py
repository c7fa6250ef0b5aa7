"""The store: every read and write of the database, one class per resource.

Handlers call one store method each; store methods open their own transaction, raise the
domain errors of ``service.errors`` and return response schemas.
"""
