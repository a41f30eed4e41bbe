"""The job worker: a Celery app whose one task loads a job by id, runs it with `sim`, and reports to the database.

`worker.app` builds the app from settings and never imports `sim` (the API uses it to enqueue);
`worker.tasks` is what the worker process runs.
"""
