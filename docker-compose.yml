# The platform with PostgreSQL and Redis. API and workers share the artifact volume.
# More workers, also on other machines: run the same image with `python -m worker`, the same
# DATABASE_URL and REDIS_URL, and the artifact volume mounted at /data.
services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: simuser
      POSTGRES_PASSWORD: simuser
      POSTGRES_DB: simuser
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U simuser"]
      interval: 5s
      retries: 10

  redis:
    image: redis:7
    command: ["redis-server", "--save", "", "--appendonly", "no"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      retries: 10

  api:
    build: .
    command: ["simuser", "serve"]
    environment: &platform-env
      DATABASE_URL: postgresql+psycopg://simuser:simuser@postgres:5432/simuser
      REDIS_URL: redis://redis:6379/0
      SIMUSER_DATA_DIR: /data
      PORT: "8000"
      HOST: 0.0.0.0
    # Inside the container the API listens on all its interfaces; outside only on the host's
    # loopback, behind whatever proxy you run.
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - artifacts:/data
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy

  worker:
    build: .
    command: ["python", "-m", "worker"]
    # Docker restarts a worker that dies; `docker compose stop` sends SIGTERM, on which the running job
    # stops, a training writes its checkpoint, and the job goes back to the queue, within the grace period.
    restart: unless-stopped
    stop_grace_period: 5m
    environment:
      <<: *platform-env
      WORKER_QUEUES: cpu
    volumes:
      - artifacts:/data
    depends_on:
      api:
        condition: service_started

volumes:
  postgres-data:
  artifacts:
