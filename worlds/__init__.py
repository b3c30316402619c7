"""aerohumanoid.worlds."""
