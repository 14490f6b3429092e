"""assets/: CAD models in the Pascal3D+ object frame (z up, front -y, centred, unit diagonal)."""
