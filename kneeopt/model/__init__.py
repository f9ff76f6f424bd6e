"""Mechanisms: URDF with closures, parameters, and the Pinocchio model built from them."""

from .build import JointSlice, PinocchioModel, build_model
from .mechanism import AngleDriver, Closure, Joint, Link, Mechanism, Parameter, Point, Probe
from .urdf import load_mechanism, mechanism_to_urdf, parse_mechanism, save_mechanism

__all__ = [
    "AngleDriver", "Closure", "Joint", "JointSlice", "Link", "Mechanism", "Parameter", "PinocchioModel",
    "Point", "Probe", "build_model", "load_mechanism", "mechanism_to_urdf", "parse_mechanism", "save_mechanism",
]
