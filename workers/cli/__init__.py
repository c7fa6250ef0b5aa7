"""The ``simknot`` command line: thin wrappers over the core and, later, the service."""
