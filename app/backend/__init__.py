"""The server side: the session engine, sessions (simulator or dVRK), goals, cameras and trackers,
recording, Rerun logging, the HTTP API and the headless CLI."""
