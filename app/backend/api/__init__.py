"""The HTTP API (FastAPI): every route submits an engine command, as the console does."""
