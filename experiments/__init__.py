"""The seed's tables and figures, reproduced (run as ``python experiments/<name>.py``)."""
