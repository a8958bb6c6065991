"""A simulated human recording HoMMI demonstrations: two free-floating UMI-style grippers with their phones and a
cap phone, driven by a task's expert plan in the task's MuJoCo scene (no robot), written in the iPhone recording
layout through ``hommi.data.iphone.writer`` so that ``make ingest`` reads them like a real export.

Modules: ``rig`` (gripper, phone and cap geometry, numpy), ``mjcf`` (the rig's MuJoCo bodies), ``motion`` (a human
body, head and hands following a ``tasks`` plan), ``arkit`` (tracking error and phone clocks), ``cameras``
(MuJoCo cameras with given pinhole intrinsics), ``world`` (scene + rig compiled), ``record`` (one demonstration and
the gripper-calibration recordings), ``generate`` (N seeded demonstrations with a manifest). CLI: ``tools.demos``.
"""
