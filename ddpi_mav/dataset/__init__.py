"""Flight logs -> aligned per-loop :class:`~ddpi_mav.learn.Trajectory` segments on the vehicle clock.

Two layers: :func:`~ddpi_mav.dataset.flight_data.flight_data` turns a read
:class:`~ddpi_mav.flightlog.FlightLog` into a :class:`~ddpi_mav.dataset.flight_data.FlightData` of
plain arrays (everything on the vehicle clock, the applied inputs taken from the autopilot's set-point
echoes, :mod:`~ddpi_mav.dataset.applied_inputs`, the tracking segments from
:mod:`~ddpi_mav.dataset.segments`); :mod:`~ddpi_mav.dataset.trajectories` cuts it into the segments a
loop may learn from and builds the augmented states and realised inputs (:mod:`ddpi_mav.quad.loops`).
Only the tracking phase in OFFBOARD is used: a window never spans a telemetry gap, a mode change or two logs.
"""
