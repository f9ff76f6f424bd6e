"""The closure and driver kinds a mechanism may use, in one place.

A closure kind is one behaviour class in :mod:`kneeopt.kinematics.closures` plus its file
spec in :mod:`kneeopt.model.kinds`; a driver kind is one class in
:mod:`kneeopt.kinematics.drivers` (plus a spec when it has a ``<driver type=...>``
element). The spec lives in the model layer because the loader and the exporter
(:mod:`kneeopt.model.urdf`) and the views must read and write a kind's element without
importing Pinocchio's solver side or CasADi; everything that computes lives here, in
the kinematics layer, and the NLP layer reaches the CasADi form through the same class.

How to add a closure kind
-------------------------
1. In :mod:`kneeopt.model.kinds`, write a :class:`~kneeopt.model.kinds.ClosureSpec`
   subclass decorated with ``@register_closure_spec``: ``kind`` (the ``type`` attribute),
   ``parse(el, cx, name)`` (read and validate the attributes through ``cx``: points,
   joints, new parameters, numbers; return a :class:`~kneeopt.model.kinds.Closure` with
   its values in ``attrs``), ``attributes(c, mech)`` (the same attributes for writing
   back), ``size(c)`` (number of equations) and, if a view should draw it,
   ``drawings(c, mech)`` (:class:`~kneeopt.model.kinds.Segment`,
   :class:`~kneeopt.model.kinds.Contact`).
2. In :mod:`kneeopt.kinematics.closures`, write a
   :class:`~kneeopt.kinematics.closures.ClosureTerm` subclass decorated with
   ``@register_closure``, with the same ``kind``: ``frames``/``oriented`` (the frames it
   reads), ``unit`` ('m' or 'rad'), ``value(bk)`` and ``jacobian(bk)`` over a
   :class:`~kneeopt.kinematics.state.BatchKinematics`, ``expression(frames, theta, index, q)``
   over the twin's placements, and ``example``: a small mechanism file that uses the kind.
3. Nothing else: the loader, the exporter, the solver, the NLPs, the sensitivity analysis
   and the viewer find the kind through the registries, and ``tests/test_kind_contract.py``
   checks the new class (both forms equal to 1e-12, Jacobians against finite differences
   on the manifold, parameter derivatives against finite differences) on its example.

A driver kind is one :class:`~kneeopt.kinematics.drivers.Driver` subclass decorated with
``@register_driver`` (``kind``, ``names(mech)``, ``value``, ``jacobian``, ``expression``,
``example``); :func:`~kneeopt.kinematics.drivers.make_driver` tries the kinds in
registration order.
"""

from __future__ import annotations

from ..model.kinds import CLOSURE_SPECS, DRIVER_SPECS
from .closures import CLOSURE_TERMS, ClosureTerm, closure_term, closure_terms
from .drivers import DRIVER_KINDS, Driver, available_drivers, make_driver

__all__ = ["CLOSURE_SPECS", "CLOSURE_TERMS", "DRIVER_KINDS", "DRIVER_SPECS", "ClosureTerm", "Driver",
           "available_drivers", "closure_term", "closure_terms", "make_driver"]
