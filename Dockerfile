# One image for the API and the workers; docker-compose.yml picks the command.
FROM python:3.11-slim

RUN apt-get update \
    && apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
# torch first and alone, pinned like pyproject.toml.
RUN pip install --no-cache-dir torch==2.13.0
COPY pyproject.toml README.md ./
COPY sim ./sim
COPY core ./core
COPY backend ./backend
COPY worker ./worker
COPY simuser ./simuser
COPY frontend ./frontend
RUN pip install --no-cache-dir .

ENV SIMUSER_DATA_DIR=/data MUJOCO_GL=egl PORT=8000
VOLUME /data
EXPOSE 8000
CMD ["simuser", "serve"]
