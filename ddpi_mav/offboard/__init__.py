"""Offboard flight: commanders (MAVLink, MAVSDK), the fixed-rate streamer, saturation and stop reasons."""
