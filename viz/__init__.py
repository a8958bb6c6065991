"""Visualisation of HoMMI data with rerun: a library between the services and the other libraries (it uses
``recording`` and ``hommi``; ``services.viz`` and ``tools.viz`` use it). Only the viewers import it, so the rest of
the project never imports rerun.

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
"""
