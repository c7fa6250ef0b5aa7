"""What each job kind does: thin glue between the service's job spec and the core.

``runner`` claims a job, keeps it alive with heartbeats, and reports success, failure or
cancellation; one module per kind turns the spec into core calls and posts the results.
"""
