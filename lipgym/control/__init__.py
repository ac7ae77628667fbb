"""Analytical walking controller building blocks: sensing, whole-body IK, static feed-forward."""

from lipgym.control.sensors import UNLOADED_FZ, ContactMeasurement, com_state, measure_contacts

__all__ = ["UNLOADED_FZ", "ContactMeasurement", "com_state", "measure_contacts"]
