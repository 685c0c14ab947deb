"""The model layer: bodies (deformable, rigid), their boundary conditions, the contact
pairs between them and one global DOF numbering (docs/architecture.md, "model/")."""

from tetcontact.model.body import DEFORMABLE, RIGID, Body, Driven
from tetcontact.model.dofmap import DofMap
from tetcontact.model.load import BodyLoad, LoadTable, SurfaceLoad
from tetcontact.model.motion import VelocityProfile
from tetcontact.model.problem import ContactPair, Problem
from tetcontact.model.rigid import Placement, RigidMotion

__all__ = ["Body", "BodyLoad", "ContactPair", "DEFORMABLE", "DofMap", "Driven", "LoadTable",
           "Placement", "Problem", "RIGID", "RigidMotion", "SurfaceLoad", "VelocityProfile"]
