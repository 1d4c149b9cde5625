"""slipfit: fit SLIP walking models with a moving centre of pressure to gait data."""
__version__ = "0.1.0"
