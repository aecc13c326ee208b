"""Learning-from-demonstration planners: ``promp`` and ``dmp`` (the ``lfd`` extra).

Both learn from the recorded healthy-limb motion itself, mirrored onto the affected side, where
every other planner sees only the keypoints (``Planner.planned_from``):

- :class:`~trajbench.planners.lfd.promp.ProMPPlanner` learns a distribution of motions from the
  other trials of the same subject, task and arm (leave-one-out: never the planned trial) and
  conditions it on the planned trial's keypoints and duration;
- :class:`~trajbench.planners.lfd.dmp.DMPPlanner` imitates the planned trial's own recording
  with a dynamical movement primitive, its start and goal set to the first and last keypoint.

The library, ``movement-primitives`` (DFKI, BSD-3), is imported when a plan is made, so that the
planners are listed and their settings read without it (``docs/planners.md``).
"""
