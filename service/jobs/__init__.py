"""Job kinds, their Celery task names and queues, and how jobs reach the broker."""
