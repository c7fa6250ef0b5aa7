"""The dashboard: static pages at ``/ui/`` that read the JSON API with the user's token."""
