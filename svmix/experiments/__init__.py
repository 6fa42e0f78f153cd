"""Training/evaluation protocol (protocol.py) and self-describing run folders (runs.py)."""
