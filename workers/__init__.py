"""SimKnoT's workers: the algorithm core (``workers.core``) and, later, the Celery side.

Importing this package does nothing: the core can be used from a notebook with no server.
"""
