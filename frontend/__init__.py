"""The web UI served by the backend (``frontend/web``) and the Viser replay viewer (`frontend.viewer`)."""
