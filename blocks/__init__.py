"""freqsep blocks: the block contract (:mod:`.base`) and the block families."""

from .arithmetic import Gain, Sum
from .autolevel import AutoExcitation
from .base import Block, BlockError, Port, kernel
from .delayless import DelaylessRegionController, DelaylessRegionFxRLS
from .excitation import Excitation
from .feedforward import FilteredReference, FxRLSController
from .fir import FIR, FIRBank
from .fullband import FullbandFxNLMS, FullbandFxRLS
from .fxnlms import FxNLMSController
from .identification import NLMSIdentifier, SubbandIdentifier
from .identification_check import IdentificationCheck
from .iir import IIR
from .joint import (
    CrossCorrelationIdentifier,
    FIRReference,
    FxRLSFollower,
    JointFxRLSController,
)
from .plantwatch import PlantWatch
from .probe import Probe
from .recorded_excitation import RecordedExcitation
from .rls import RLS
from .routing import Delay, Demux, Mux, TappedDelay
from .scheduling import RegionScheduler
from .secondary_path import OnlineSecondaryPath
from .sources import ArraySource, Constant, Sine, WhiteNoise
from .split_identifier import SplitRLSIdentifier
from .statespace import StateSpace

__all__ = [
    "AutoExcitation",
    "Block",
    "BlockError",
    "Port",
    "kernel",
    "ArraySource",
    "WhiteNoise",
    "Sine",
    "Constant",
    "Gain",
    "Sum",
    "Delay",
    "TappedDelay",
    "Mux",
    "Demux",
    "FIR",
    "FIRBank",
    "IIR",
    "StateSpace",
    "RLS",
    "PlantWatch",
    "Probe",
    "SubbandIdentifier",
    "NLMSIdentifier",
    "IdentificationCheck",
    "FilteredReference",
    "FxRLSController",
    "RegionScheduler",
    "Excitation",
    "CrossCorrelationIdentifier",
    "FIRReference",
    "JointFxRLSController",
    "FxRLSFollower",
    "FxNLMSController",
    "DelaylessRegionController",
    "DelaylessRegionFxRLS",
    "SplitRLSIdentifier",
    "RecordedExcitation",
    "FullbandFxRLS",
    "FullbandFxNLMS",
    "OnlineSecondaryPath",
]
