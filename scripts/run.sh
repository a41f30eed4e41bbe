#!/usr/bin/env bash
# Runs the platform: migrates the database, starts one worker in the background and the API in
# the foreground. Embedded defaults need no server (SQLite database and broker under
# $SIMUSER_DATA_DIR); DATABASE_URL and REDIS_URL switch to PostgreSQL and Redis.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${VENV:-.venv}
export SIMUSER_DATA_DIR=${SIMUSER_DATA_DIR:-$PWD/data}
export PORT=${PORT:-8000}

"$VENV/bin/simuser" db upgrade
"$VENV/bin/python" -m worker &
worker=$!
trap 'kill "$worker" 2>/dev/null; wait "$worker" 2>/dev/null' EXIT INT TERM

echo "simuser: open http://127.0.0.1:$PORT/ in a browser (OpenAPI: http://127.0.0.1:$PORT/docs), data in $SIMUSER_DATA_DIR"
echo "simuser: create a user and its API token with: SIMUSER_DATA_DIR=$SIMUSER_DATA_DIR $VENV/bin/simuser users create NAME"
"$VENV/bin/simuser" serve
