"""Quadrotor specifics: references, loop definitions, the thrust/attitude cascade, behaviour policies."""
