"""The live service (FastAPI, viser): orchestrates and exposes the spinoza library."""
