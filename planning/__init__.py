"""Trajectory planning: firmware polynomials, min-snap segments, flatness and the view cone."""
