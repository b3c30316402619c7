"""aerohumanoid.control."""
