"""Mechanisms: URDF with closures, parameters, and the Pinocchio model built from them."""

from .build import JointSlice, PinocchioModel, build_model
from .mechanism import AngleDriver, Closure, Joint, Link, Mechanism, Parameter, Point, Probe
from .mirror import MirrorWarning, mechanism_for_side, mirror_configuration, mirror_mechanism
from .urdf import load_mechanism, mechanism_to_urdf, parse_mechanism, save_mechanism

__all__ = [
    "AngleDriver", "Closure", "Joint", "JointSlice", "Link", "Mechanism", "MirrorWarning", "Parameter",
    "PinocchioModel", "Point", "Probe", "build_model", "load_mechanism", "mechanism_for_side", "mechanism_to_urdf",
    "mirror_configuration", "mirror_mechanism", "parse_mechanism", "save_mechanism",
]
