"""The job worker: a Celery app whose one task loads a job by id, runs it with `sim`, and reports to the database.

`worker.app` builds the app from settings and never imports `sim`; `worker.tasks` is what the worker process
runs. The API does not import this package: it enqueues by task name through `core.queue`.
"""
