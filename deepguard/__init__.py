"""DeepGuard: runtime safety guards for DNN-driven vehicles."""
__version__ = "0.1.0"
