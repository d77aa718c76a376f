"""The simulated robot: MuJoCo plant, mismatch, sensors and scenes."""
