<?xml version="1.0"?>
<!-- Broken on purpose: an SDF file, not a URDF -->
<sdf version="1.6"><model name="m"/></sdf>
