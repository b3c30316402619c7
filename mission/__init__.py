"""aerohumanoid.mission."""
