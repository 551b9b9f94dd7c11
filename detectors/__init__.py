"""The UKF-bank actuator fault detector of Yang et al. (2013), and its extensions.

Modules: :mod:`detectors.ukf` (a public batched UKF for any model, equivalent to
filterpy's; the bank does not run it), :mod:`detectors.ukf_lanes` (the bank's lane-wise
UKF kernels), :mod:`detectors.bank_kernel` (one compiled call per bank step),
:mod:`detectors.process_model` (the paper's augmented models on the plant's aerodynamics,
in the air's frame), :mod:`detectors.bank` (the bank of two UKFs on the paper's sensors),
:mod:`detectors.inertial_bank` (the same pair on a small UAS's: accelerometers, RPM,
lagged pitot, each channel as it arrives),
:mod:`detectors.decision` (healthy servos, calibration, flags, detection times, kinds),
:mod:`detectors.wrappers` (Gymnasium observation wrapper), :mod:`detectors.vector_wrappers`
(its vector-environment counterpart), :mod:`detectors.metrics` (figures of one recorded
flight), :mod:`detectors.campaign` (the fault-detection campaign over turbulence and model
error), :mod:`detectors.figures` (figure pieces for recorded runs).
"""

# isort: off
from uasfault_env import _numba_cache  # noqa: F401  (first: keys numba's cache by source)
# isort: on

from detectors.bank import BankParams, UKFBank
from detectors.decision import DecisionParams, FaultDecision
from detectors.inertial_bank import InertialBank
from detectors.vector_wrappers import UKFBankVectorObservation
from detectors.wrappers import UKFBankObservation

__all__ = ["BankParams", "DecisionParams", "FaultDecision", "InertialBank", "UKFBank",
           "UKFBankObservation", "UKFBankVectorObservation"]
