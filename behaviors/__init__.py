"""aerohumanoid.behaviors."""
