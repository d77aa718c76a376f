<?xml version="1.0"?>
<!-- Broken on purpose: no links at all -->
<robot name="broken">

</robot>
