"""FreeCAD document objects of sizingwb (headless-safe, no Qt).

* :mod:`sizingwb.app.objects`: the ``SizingField``, ``BoundaryLayer`` and
  ``SizingMesh`` FeaturePython objects and their ``make_*`` functions;
* :mod:`sizingwb.app.progress`: progress / cancel hooks for their builds;
* :mod:`sizingwb.app.properties`, :mod:`sizingwb.app.links`: the objects'
  property tables and the selection <-> LinkSubList conversion;
* :mod:`sizingwb.app.persistence`: the save / restore hooks shared by the
  proxies of the objects and of their view providers.

This file imports nothing, so ``import sizingwb.app.progress`` stays light.
FCStd files store the proxies' class paths
(``sizingwb.app.objects.SizingFieldProxy`` ...): never move those classes.
"""
