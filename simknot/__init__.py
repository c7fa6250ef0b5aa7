"""SimKnoT from Python, without the workers or torch.

* :class:`Client`: the REST API (tasks, knowledge bases, sequences, jobs, runs, artifacts),
  with pages followed, retries, idempotent creates and DataFrames (``simknot[notebook]``).
* :func:`load_folder`: an offline ``simknot lifelong`` folder as the same record and frames.
* :mod:`simknot.export`: a sequence into MLflow or TensorBoard.
* :mod:`simknot.local`: start ``simknot serve`` / ``api`` / workers on this machine.
"""

from simknot.client import Client
from simknot.errors import ApiError, SequenceFailedError
from simknot.records import SequenceRecord, load_folder
from simknot.sequence_files import SequenceFileError

__all__ = [
    "ApiError",
    "Client",
    "SequenceFailedError",
    "SequenceFileError",
    "SequenceRecord",
    "load_folder",
]
