"""What the API (`backend`) and the workers (`worker`) share, so that neither imports the other.

Settings, the database (engine, models, migrations), artifact storage, the job folder layout and the job
queue's names, with the client that enqueues a job by task name. Nothing here imports `sim`, MuJoCo or torch.
"""
