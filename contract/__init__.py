"""The wire contract between the service and its workers, written once for both sides.

Plain pydantic models and constants only: the service imports it (it still never imports
``workers`` or torch), and so do the worker's jobs and client. ``jobs`` holds the job kinds,
statuses and queues; ``specs`` what each kind's job spec carries, with the defaults.
"""
