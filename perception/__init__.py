"""aerohumanoid.perception."""
