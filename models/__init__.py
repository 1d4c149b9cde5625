"""Physics of the bipedal SLIP with a moving centre of pressure (SPEC sections 1-6)."""
from .params import COP_LAWS, TOUCHDOWN_LAWS, PARAM_NAMES, PARAM_SPECS, ModelConfig, Params
from .units import G, Scale
from .dynamics import PhaseModel, phase_model
from .case import ApexState, Case, parse_case
from .simulate import Gait, simulate, simulate_case
from .stability import apex_return_map, return_map_eigenvalues, return_map_jacobian

__all__ = ["COP_LAWS", "TOUCHDOWN_LAWS", "PARAM_NAMES", "PARAM_SPECS", "ModelConfig", "Params",
           "G", "Scale", "PhaseModel", "phase_model", "ApexState", "Case", "parse_case",
           "Gait", "simulate", "simulate_case", "apex_return_map", "return_map_eigenvalues",
           "return_map_jacobian"]
