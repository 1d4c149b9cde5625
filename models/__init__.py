"""Physics of the bipedal SLIP with a moving centre of pressure (SPEC sections 1-6)."""
from .params import COP_LAWS, TOUCHDOWN_LAWS, PARAM_NAMES, PARAM_SPECS, ModelConfig, Params
from .units import G, Scale
from .dynamics import PhaseModel, phase_model

__all__ = ["COP_LAWS", "TOUCHDOWN_LAWS", "PARAM_NAMES", "PARAM_SPECS", "ModelConfig", "Params",
           "G", "Scale", "PhaseModel", "phase_model"]
