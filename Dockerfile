# One image for every SimKnoT process: `simknot migrate`, `simknot api`, `simknot worker`.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 \
    MUJOCO_GL=egl SIMKNOT_DATA_DIR=/data
RUN apt-get update && apt-get install -y --no-install-recommends git libgl1 libglib2.0-0 \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
# The CPU build of torch, pinned as in pyproject.toml (the default wheel is a CUDA build).
RUN pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
COPY pyproject.toml README.md alembic.ini ./
COPY contract contract
COPY service service
COPY simknot simknot
COPY workers workers
COPY migrations migrations
RUN pip install '.[s3]'
VOLUME /data
EXPOSE 8000
CMD ["simknot", "--help"]
