"""Visualisation of HoMMI data with rerun (a library: no zenoh session, no service imports of its own but the two
format modules named below). Imported only by the viewers; the rest of the project never imports rerun.

- ``config``     ``DrawConfig``: what is drawn and how often (no rerun import)
- ``paths``      entity paths and timelines
- ``draw``       ``Drawer``: project messages -> rerun entities (live, recordings, evaluation)
- ``robot``      the RB-Y1M meshes and forward kinematics at a measured state
- ``shapes``     primitive geoms as triangle meshes
- ``history``    recent robot poses by time (to place camera frames at their capture pose)
- ``arm_mask``   the policy's arm mask (imported from the policy's representation code)
- ``blueprint``  the default layouts
- ``serve``      the served web viewer + gRPC stream, ``.rrd`` files
- ``recording``  MCAP recordings on their own timeline; ``save_rrd(mcap, rrd)``
- ``dataset``    dataset episodes in the UMI/HoMMI replay-buffer layout

Until the format code moves to libraries (the lead's ``recording/``, issue 11's policy library), ``recording``
reads MCAP through ``services.recorder.reader`` and ``arm_mask`` uses ``services.policy_server.hommi.head_points``.
"""
