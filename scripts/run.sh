#!/usr/bin/env bash
# Runs the platform: migrates the database, then runs the supervised worker (`python -m worker.supervise`:
# restarted whenever it dies) and the API until one of them ends or this script gets SIGINT, SIGTERM or
# SIGHUP. Then it stops both and waits for them: the API (its replay viewers end with it) and the worker warm
# (a running training writes its checkpoint and goes back to the queue). Embedded defaults need no server
# (SQLite database and broker under $SIMUSER_DATA_DIR); DATABASE_URL and REDIS_URL switch to PostgreSQL and
# Redis.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${VENV:-.venv}
export SIMUSER_DATA_DIR=${SIMUSER_DATA_DIR:-$PWD/data}
export PORT=${PORT:-8000}

"$VENV/bin/python" -m backend db upgrade

api="" supervisor="" stopping=""
stop() {
    if [ -z "$stopping" ]; then
        stopping=yes
        echo "simuser: stopping the API and the worker (a running job checkpoints and goes back to the queue)" >&2
        kill -TERM "$api" "$supervisor" 2>/dev/null || true
    fi
}
trap stop INT TERM HUP

"$VENV/bin/python" -m worker.supervise &
supervisor=$!
"$VENV/bin/python" -m backend serve &
api=$!

echo "simuser: open http://127.0.0.1:$PORT/ in a browser (OpenAPI: http://127.0.0.1:$PORT/docs), data in $SIMUSER_DATA_DIR"
echo "simuser: create a user and its API token with: SIMUSER_DATA_DIR=$SIMUSER_DATA_DIR $VENV/bin/simuser users create NAME"
echo "simuser: Ctrl+C stops the platform; health at http://127.0.0.1:$PORT/healthz"

# Returns when either process ends, or at once when a signal ran the trap.
wait -n "$api" "$supervisor" || true
if [ -z "$stopping" ]; then
    kill -0 "$api" 2>/dev/null || echo "simuser: the API ended" >&2
    kill -0 "$supervisor" 2>/dev/null || echo "simuser: the worker's supervisor ended" >&2
fi
stop
# A second Ctrl+C interrupts a wait but must not leave the warm shutdown behind.
for pid in "$api" "$supervisor"; do
    while kill -0 "$pid" 2>/dev/null; do
        wait "$pid" || true
    done
done
