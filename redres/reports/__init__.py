"""The reports: what a person reads. :mod:`~redres.reports.compare` (tables of differences),
:mod:`~redres.reports.plot` (figures; the only package that imports matplotlib),
:mod:`~redres.reports.scene` (the work cell's volumes as the figures draw them, in numpy),
:mod:`~redres.reports.meshes` (a motion measured on the URDF's own collision meshes, with
pinocchio and coal, on the scene of :mod:`~redres.reports.mesh_scene`),
:mod:`~redres.reports.paper` (the ``redres paper`` pipeline) and
:mod:`~redres.reports.bench` (``redres bench``). Nothing below this layer imports it.
"""
