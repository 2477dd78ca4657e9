"""Robot descriptions and robot-side models (JAXON, racket)."""
