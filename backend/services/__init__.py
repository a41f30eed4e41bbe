"""The service layer: each function does one piece of business over a session, commits, and raises domain errors."""
